"""ICT-FaceKit's shape model (beyond the paper): a face is the neutral template plus identity modes
and expression shapes,

    neutral + sum_j c_j (identity_j - neutral) + sum_e w_e (expression_e - neutral),

with the identity coefficients ``c_j`` unit-variance by construction of the model and the ARKit
expression weights ``w_e`` in [0, 1]. The synthetic subjects (:mod:`facesynth.synth`,
:mod:`facesynth.expression.synthetic`) are composed with :func:`compose_shape`; the shape prior
(:mod:`facesynth.fit.prior`) fits coefficients to the mode fields of :func:`mode_fields` and
composes its mesh with :func:`add_modes`.
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import cache
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from facesynth.errors import InputError
from facesynth.template.ict import ict_shape_names, load_ict_shape, load_template
from facesynth.template.model import Template
from facesynth.typing import F64

__all__ = ["IDENTITY_MODES", "add_modes", "compose_shape", "mode_fields", "random_identity"]


# Identity modes of a random subject: the first ten of ICT's ``identity*.obj`` files.
IDENTITY_MODES = 10


def random_identity(rng: np.random.Generator, *, n_modes: int = IDENTITY_MODES, sigma: float = 1.0) -> F64:
    """(n_modes,) float64 identity coefficients of a random person, ``c_j ~ N(0, sigma^2)``."""
    out: F64 = rng.normal(0.0, sigma, size=n_modes)
    return out


def compose_shape(
    template: Template,
    identity: ArrayLike = (),
    expression: Mapping[str, float] | None = None,
    *,
    base: ArrayLike | None = None,
    root: Path | None = None,
) -> F64:
    """(V, 3) float64 vertices ``base + sum_j c_j (identity_j - neutral) + sum_e w_e (expr_e - neutral)``.

    Args:
        template: the neutral (its vertices are what every mode is measured from).
        identity: (n,) coefficients ``c_j`` of the modes ``identity000`` .. ``identity{n-1:03d}``.
        expression: ICT expression shape -> weight ``w_e``, added in the mapping's order.
        base: (V, 3) the shape the modes are added to (default: the neutral), e.g. a subject's
            identity when composing its expressions.
        root: the ICT-FaceKit folder of the shape files (default: the data root's).

    The modes are added one by one, in that order (the synthetic scenes' meshes depend on the
    summation order to the last bit, and their seeds are fixed in tests and benchmarks).
    """
    neutral = template.vertices
    verts: F64 = neutral.copy() if base is None else np.array(base, dtype=np.float64)
    if verts.shape != neutral.shape:
        raise InputError(f"base: expected shape {neutral.shape} (the template's vertices), got {verts.shape}")
    coeffs = np.asarray(identity, dtype=np.float64).reshape(-1)
    for j, cj in enumerate(coeffs):
        verts += cj * (load_ict_shape(f"identity{j:03d}", root) - neutral)
    for name, weight in (expression or {}).items():
        verts += weight * (load_ict_shape(name, root) - neutral)
    return verts


@cache
def mode_fields(kind: str, root: Path | None = None) -> tuple[tuple[str, ...], F64]:
    """Names and (M, V, 3) float64 displacement fields ``shape - neutral`` of every ``"identity"``
    or every ``"expression"`` shape of the model (cached, read-only)."""
    if kind not in ("identity", "expression"):
        raise InputError(f"kind: expected 'identity' or 'expression', got {kind!r}")
    names = ict_shape_names(root)[kind]
    neutral = load_template(root).vertices
    stack = np.stack([load_ict_shape(n, root) - neutral for n in names])
    stack.setflags(write=False)
    return tuple(names), stack


def add_modes(vertices: ArrayLike, coefficients: ArrayLike, fields: ArrayLike) -> F64:
    """(V, 3) float64 ``vertices + sum_m c_m fields_m`` for (M,) ``coefficients`` and (M, V, 3)
    ``fields`` (from :func:`mode_fields`), as one tensor contraction.

    The same composition as :func:`compose_shape`, summed in BLAS's order: it agrees with the
    mode-by-mode sum to rounding, not bit for bit.
    """
    out: F64 = np.asarray(vertices, dtype=np.float64) + np.tensordot(
        np.asarray(coefficients, dtype=np.float64), np.asarray(fields, dtype=np.float64), axes=1
    )
    return out
