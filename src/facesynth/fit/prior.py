"""A statistical shape prior (beyond the paper): fit ICT-FaceKit's shape modes to the marked
points, then let the RBF absorb what the modes cannot explain.

Thirteen points are too few for the RBF alone: between them it can only interpolate smoothly
from the generic face. The template comes with identity modes (``identity000..009``, a
person-to-person basis) and ARKit expression shapes; a face is much more likely to be the
template plus a few of those than an arbitrary smooth deformation. With ``B`` the modes at the
marked vertices, the coefficients minimise

    |(T + B c) - p|^2 / sigma_data^2 + sum_j (c_j / sigma_j)^2,

a bounded linear least-squares problem (:func:`scipy.optimize.lsq_linear`; expression weights in
[0, 1], identity coefficients within ±4 σ). The marked points are in the template's frame only
up to a similarity (pose recovery fixes the gauge by aligning them to the template), so the
solve includes the similarity's 7 infinitesimal motions as free unknowns, and is repeated after
aligning the points to the model (to remove what the linearisation leaves).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import lsq_linear

from facesynth.checks import as_array
from facesynth.errors import InputError, InsufficientDataError
from facesynth.geometry import similarity_align
from facesynth.template import Template
from facesynth.template.shape_model import add_modes, mode_fields
from facesynth.typing import F64

__all__ = ["ShapePrior", "expression_shape", "fit_shape_change", "fit_shape_prior", "shape_modes"]

# Prior standard deviations of the coefficients: identity modes are unit-variance by
# construction of the ICT model; an expression is absent unless the points ask for it. At 0.3
# the 68 marks of a neutral face took eyeSquint, cheekSquint and browDown at 0.8-1.0 and lost
# 0.3-0.8 dB in held-out views; at 0.15 they cost the neutral nothing measurable and still open
# a smile's mouth (benchmarks/accuracy_holdout.py, see the README).
IDENTITY_SIGMA = 1.0
EXPRESSION_SIGMA = 0.15
# Expression shapes the marks do not fit. Gaze (ARKit's eyeLook*) turns the eyeballs, and
# landmarks on the lids do not see where the eyes look (a neutral's marks took eyeLookIn and
# eyeLookUp at 1.0). The jaw shapes (jawOpen, jawForward, jawLeft/Right) carry the lower teeth
# and the mouth's inside: opened for a tongue stuck out, they showed the photograph's tongue
# and lips painted on teeth in held-out views (-0.9 dB); the lips still part by the mouth shapes.
UNFITTED_PREFIXES = ("eyeLook", "jaw")
# Expected misfit of a marked 3D point, cm (triangulation error plus what the modes miss).
DATA_SIGMA_CM = 0.1
ALIGN_ROUNDS = 3


@dataclass(frozen=True, eq=False)
class ShapePrior:
    """Fitted mode coefficients and the mesh they give.

    Attributes:
        vertices: (V, 3) float64 ``T + sum_j c_j mode_j``, in the template frame.
        coefficients: mode name -> coefficient.
        residual_cm: RMS distance of the marked points from the model after the fit.
    """

    vertices: F64
    coefficients: dict[str, float]
    residual_cm: float


def shape_modes(kinds: Sequence[str], root: Path | None = None) -> tuple[tuple[str, ...], F64, F64]:
    """Mode names, (M, V, 3) displacement fields and (M,) prior sigmas for the chosen kinds
    (the gaze and jaw shapes left out, :data:`UNFITTED_PREFIXES`)."""
    names: list[str] = []
    fields: list[F64] = []
    sigmas: list[float] = []
    for kind in kinds:
        if kind not in ("identity", "expression"):
            raise InputError(f"modes: expected 'identity' and/or 'expression', got {kind!r}")
        n, f = mode_fields(kind, root)
        keep = [i for i, name in enumerate(n) if not name.startswith(UNFITTED_PREFIXES)]
        names += [n[i] for i in keep]
        fields.append(f[keep])
        sigmas += [IDENTITY_SIGMA if kind == "identity" else EXPRESSION_SIGMA] * len(keep)
    return tuple(names), np.concatenate(fields), np.asarray(sigmas)


def _similarity_basis(points: F64) -> F64:
    """(3n, 7) infinitesimal similarity motions of (n, 3) points: 3 shifts, 3 turns, 1 scaling."""
    centred = points - points.mean(axis=0)
    eye = np.eye(3)
    cols = [np.tile(eye[a], len(points)) for a in range(3)]
    cols += [np.cross(eye[a], centred).ravel() for a in range(3)]
    cols.append(centred.ravel())
    out: F64 = np.stack(cols, axis=1)
    return out


def _mode_system(
    targets: Mapping[int, ArrayLike], modes: Sequence[str]
) -> tuple[tuple[str, ...], F64, F64, NDArray[np.int64], F64, F64]:
    """The modes (names, (M, V, 3) fields, (M,) sigmas), the targets' sorted vertex ids and
    (n, 3) positions, and the (3n, M) modes at those vertices."""
    names, fields, sigmas = shape_modes(modes)
    ids = np.array(sorted(targets), dtype=np.int64)
    goal = np.array([np.asarray(targets[int(v)], dtype=np.float64) for v in ids])
    B = fields[:, ids, :].reshape(len(names), -1).T
    return names, fields, sigmas, ids, goal, B


def fit_shape_prior(
    template: Template,
    targets: Mapping[int, ArrayLike],
    *,
    modes: Sequence[str] = ("identity", "expression"),
    data_sigma_cm: float = DATA_SIGMA_CM,
    base: ArrayLike | None = None,
) -> ShapePrior:
    """Fit shape-mode coefficients to 3D points (see the module docstring).

    ``base`` (V, 3): the shape the modes are added to, instead of the template's (e.g. the
    template with an expression already fitted, :func:`expression_shape`)."""
    if len(targets) < 4:
        raise InsufficientDataError(
            "targets: the shape prior needs at least 4 points (it aligns them by a similarity), "
            f"got {len(targets)}"
        )
    if not data_sigma_cm > 0:
        raise InputError(f"data_sigma_cm: expected a positive length, got {data_sigma_cm}")
    names, fields, sigmas, ids, goal, B = _mode_system(targets, modes)
    T = template.vertices if base is None else as_array(base, "base", template.vertices.shape)
    expression = np.array([not n.startswith("identity") for n in names])
    lower = np.where(expression, 0.0, -4.0 * sigmas)
    upper = np.where(expression, 1.0, 4.0 * sigmas)
    # The points' frame differs from the template's by a small similarity: solve for it with
    # the modes (its 7 infinitesimal motions as free extra columns) rather than alternating,
    # which converges slowly because the modes themselves contain some scaling and shifting.
    G = _similarity_basis(T[ids])
    M, n_sim = len(names), G.shape[1]
    A = np.vstack(
        [np.hstack([B, G]) / data_sigma_cm, np.hstack([np.diag(1.0 / sigmas), np.zeros((M, n_sim))])]
    )
    lo = np.concatenate([lower, np.full(n_sim, -np.inf)])
    hi = np.concatenate([upper, np.full(n_sim, np.inf)])
    coeffs = np.zeros(M)
    points = goal
    for _ in range(ALIGN_ROUNDS):
        b = np.concatenate([(points - T[ids]).ravel() / data_sigma_cm, np.zeros(M)])
        coeffs = lsq_linear(A, b, bounds=(lo, hi), method="bvls").x[:M]
        model = T[ids] + (B @ coeffs).reshape(-1, 3)
        points = similarity_align(goal, model).apply(goal)
    # Express the model in the targets' own frame, so the RBF then moves the marked vertices
    # exactly onto them.
    model_vertices = add_modes(T, coeffs, fields)
    back = similarity_align(model_vertices[ids], goal)
    vertices = back.apply(model_vertices)
    residual = float(np.sqrt(np.mean(np.sum((vertices[ids] - goal) ** 2, axis=1))))
    return ShapePrior(
        vertices=vertices,
        coefficients={n: float(c) for n, c in zip(names, coeffs, strict=True)},
        residual_cm=residual,
    )


def fit_shape_change(
    template: Template,
    start: ArrayLike,
    targets: Mapping[int, ArrayLike],
    *,
    modes: Sequence[str] = ("identity",),
    data_sigma_cm: float = DATA_SIGMA_CM,
) -> ShapePrior:
    """A change of the shape-mode coefficients that moves the mesh ``start`` towards ``targets``.

    For a refinement that adds constraints to a fit already made (the head's outline,
    :mod:`facesynth.fit.silhouette`): the coefficients' change ``d`` minimises

        |B d - (p - start)|^2 / sigma_data^2 + sum_j (d_j / sigma_j)^2

    over the targets (those that hold a vertex where it is say ``B d = 0`` there), and the mesh
    becomes ``start + sum_j d_j mode_j``. No similarity is solved for: ``start`` is already in
    the targets' frame. ``coefficients`` are the changes, ``residual_cm`` the targets' RMS
    distance from the moved mesh.

    Args:
        start: (V, 3) the mesh being refined (template topology).
        targets: vertex id -> (3,) target position, at least one.
    """
    v0 = as_array(start, "start", template.vertices.shape)
    if not targets:
        raise InsufficientDataError("targets: the shape change needs at least one point")
    if not data_sigma_cm > 0:
        raise InputError(f"data_sigma_cm: expected a positive length, got {data_sigma_cm}")
    names, fields, sigmas, ids, goal, B = _mode_system(targets, modes)
    A = np.vstack([B / data_sigma_cm, np.diag(1.0 / sigmas)])
    b = np.concatenate([(goal - v0[ids]).ravel() / data_sigma_cm, np.zeros(len(names))])
    change, *_ = np.linalg.lstsq(A, b, rcond=None)
    vertices = add_modes(v0, change, fields)
    residual = float(np.sqrt(np.mean(np.sum((vertices[ids] - goal) ** 2, axis=1))))
    return ShapePrior(
        vertices=vertices,
        coefficients={n: float(c) for n, c in zip(names, change, strict=True)},
        residual_cm=residual,
    )


def expression_shape(template: Template, prior: ShapePrior) -> F64:
    """(V, 3) the template with only the expression part of a fitted ``prior``: the shape the
    stereo refits add identity modes to (:func:`facesynth.fit.stereo.refine_with_stereo`)."""
    names, fields, _ = shape_modes(("expression",))
    coeffs = np.array([prior.coefficients.get(n, 0.0) for n in names])
    return add_modes(template.vertices, coeffs, fields)
