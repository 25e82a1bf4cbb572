"""Example-based correction of a transferred rig (after Li, Weise and Pauly, "Example-Based
Facial Rigging", SIGGRAPH 2010): the person's captured expressions say how *their* face makes
the shapes the generic rig only guesses.

Each round finds every captured expression's weights on the current rig
(:func:`facesynth.rig.solve.solve_weights`), then changes the shapes so that their combinations
come nearer to the captured expressions. At vertex ``v``, with ``W`` the (K, S) weights of the
K examples and ``R_v`` their (K, 3) residuals, each shape's change is confined to where the
generic shape moves (``m_s(v)`` in [0, 1], Li et al.'s per-shape region) and is the smallest
that explains the residuals up to a ridge:

    c_v = argmin_c sum_k |sum_s W_ks m_s(v) c_s - R_kv|^2 + ridge * sum_s |c_s|^2,
    delta_s(v) += m_s(v) c_sv,

a (K, K) solve per vertex (K is the number of examples, a handful). Li et al. solve in the
deformation-gradient domain with the transferred shapes as the prior; here the prior is the
ridge toward no change, in vertex positions, which keeps the correction a few lines and leaves
a shape no example uses exactly as transferred. A shape the examples do not separate from
another (two shapes always active together) shares the correction with it.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import ArrayLike

from facesynth.checks import as_array
from facesynth.errors import InputError
from facesynth.geometry import cubic_ramp
from facesynth.rig.model import PersonalRig
from facesynth.rig.solve import WEIGHT_RIDGE, solve_weights
from facesynth.typing import F64

__all__ = [
    "CORRECTION_RIDGE",
    "INFLUENCE_FRACTION",
    "RESIDUAL_CAP_CM",
    "Correction",
    "captured_weights",
    "correct_rig",
    "fitted_weights",
]

# The ridge of the per-vertex solve (on weights of order 1). Chosen by leaving each of
# UTwente subject1's four captured expressions out in turn (the rig corrected by the other
# three, the fourth reproduced; mean vertex error over the narrow face): the transferred rig
# 2.48 / 3.15 / 2.01 / 2.50 mm (smile, tongue-out, tongue-side, lips-pressed); ridge 0.25:
# 1.82 / 2.50 / 1.67 / 2.33, largest change of a shape 1.8 cm; 1.0: 1.79 / 2.48 / 1.65 / 2.35,
# 1.2 cm; 4.0: 1.84 / 2.56 / 1.72 / 2.39, 0.6 cm. A smaller ridge reproduces the examples
# themselves more closely and the others no better.
CORRECTION_RIDGE = 1.0
# Residuals are taken up to this length (cm): a captured expression the generic shapes cannot
# make (a tongue out over the lower lip: 3.9 cm) should not bend every shape active in it.
RESIDUAL_CAP_CM = 1.0
# A shape may change where the transferred shape moves by at least this fraction of its largest
# motion (fully from twice that; a smooth ramp below).
INFLUENCE_FRACTION = 0.05
ROUNDS = 3


@dataclass(frozen=True)
class Correction:
    """The corrected rig.

    Attributes:
        rig: the corrected rig (its ``captured`` the last round's weights).
        error_before_mm: example -> mean distance (mm) over the measured vertices from the
            example to the transferred rig's best reproduction of it.
        error_after_mm: the same for the corrected rig.
        captured_before: example -> its weights on the rig before the correction.
    """

    rig: PersonalRig
    error_before_mm: dict[str, float]
    error_after_mm: dict[str, float]
    captured_before: dict[str, dict[str, float]]


def _influence(deltas: F64) -> F64:
    """(S, V) each shape's region: 0 where it moves under :data:`INFLUENCE_FRACTION` of its
    largest motion, 1 from twice that (a smooth ramp between)."""
    motion = np.linalg.norm(deltas, axis=2)
    top = np.maximum(motion.max(axis=1, keepdims=True), 1e-12)
    return cubic_ramp((motion / top - INFLUENCE_FRACTION) / INFLUENCE_FRACTION)


def fitted_weights(
    rig: PersonalRig, examples: Mapping[str, F64], ids: np.ndarray, only_for: Mapping[str, str] | None = None
) -> tuple[dict[str, float], F64]:
    """Each example's error (mm, mean over ``ids``) at its best weights
    (:func:`facesynth.rig.solve.solve_weights`), and those (K, S) weights; a shape of
    ``only_for`` (shape -> example) is used for that example alone."""
    only_for = only_for or {}
    errors, weights = {}, []
    for name, target in examples.items():
        shapes = tuple(n for n in rig.names if only_for.get(n, name) == name)
        fit = solve_weights(rig, target, ids, ridge=WEIGHT_RIDGE, shapes=shapes)
        w = fit.vector(rig)
        weights.append(w)
        errors[name] = float(10.0 * np.linalg.norm((rig.blend(w) - target)[ids], axis=1).mean())
    return errors, np.array(weights).reshape(len(examples), len(rig.names))


def captured_weights(rig: PersonalRig, names: Iterable[str], W: F64) -> dict[str, dict[str, float]]:
    """Example name -> its nonzero weights (shape name -> weight) from the (K, S) ``W`` of
    :func:`fitted_weights`."""
    return {
        k: {n: float(x) for n, x in zip(rig.names, w, strict=True) if x > 0.0}
        for k, w in zip(names, W, strict=True)
    }


def correct_rig(
    rig: PersonalRig,
    examples: Mapping[str, ArrayLike],
    vertices: ArrayLike,
    *,
    ridge: float = CORRECTION_RIDGE,
    rounds: int = ROUNDS,
    editable: ArrayLike | None = None,
    only_for: Mapping[str, str] | None = None,
) -> Correction:
    """Correct ``rig``'s shapes from captured ``examples`` (the module's method).

    Args:
        examples: name -> (V, 3) a captured expression aligned with the rig's neutral.
        vertices: (n,) vertex ids the weights are fitted and the errors measured over (the
            narrow face).
        editable: (V,) bool where the shapes may change (default: ``vertices``, the part
            of the captured meshes their marks and stereo points fixed; never the eyeballs,
            which turn rather than deform).
        only_for: shape -> the one example that may use it (a shape made from that example,
            e.g. ``tongueOut``); the others are reproduced without it.
    Raises:
        InputError: no examples, an example of the wrong shape, ``rounds`` < 1, a negative ridge.
    """
    if not examples:
        raise InputError("examples: expected at least one captured expression")
    if not (isinstance(rounds, int) and rounds >= 1):
        raise InputError(f"rounds: expected a positive count, got {rounds!r}")
    if ridge <= 0 or not np.isfinite(ridge):
        raise InputError(f"ridge: expected a positive number, got {ridge!r}")
    V = rig.n_vertices
    targets = {k: as_array(x, f"examples[{k!r}]", (V, 3), finite=True) for k, x in examples.items()}
    ids = np.asarray(vertices, dtype=np.int64).reshape(-1)
    if ids.size == 0 or ids.min() < 0 or ids.max() >= V:
        raise InputError(f"vertices: expected vertex ids in [0, {V}), got {ids.size} ids")
    if editable is None:
        edit = np.zeros(V, dtype=bool)
        edit[ids] = True
        for eye in rig.eyes.values():
            edit[eye] = False
    else:
        edit = np.asarray(editable, dtype=bool).reshape(-1)
        if edit.shape != (V,):
            raise InputError(f"editable: expected ({V},) bool, got shape {edit.shape}")
    before, W = fitted_weights(rig, targets, ids, only_for)  # W: (K, S)
    captured_before = captured_weights(rig, targets, W)
    region = _influence(rig.deltas) * edit[None, :]  # (S, V)
    E = np.stack(list(targets.values()))  # (K, V, 3)
    current = rig
    for _ in range(rounds):
        R = E - (current.neutral[None] + np.tensordot(W, current.deltas, axes=1))  # (K, V, 3)
        length = np.linalg.norm(R, axis=2, keepdims=True)
        R *= np.minimum(1.0, RESIDUAL_CAP_CM / np.maximum(length, 1e-12))
        M = W[None, :, :] * region.T[:, None, :]  # (V, K, S)
        G = M @ M.transpose(0, 2, 1) + ridge * np.eye(len(W))[None]
        X = np.linalg.solve(G, R.transpose(1, 0, 2))  # (V, K, 3)
        change = M.transpose(0, 2, 1) @ X  # (V, S, 3)
        deltas = current.deltas + (region.T[:, :, None] * change).transpose(1, 0, 2)
        current = replace(current, deltas=deltas)
        # The corrected rig's weights: the next round's, and the last round's report.
        after, W = fitted_weights(current, targets, ids, only_for)
    return Correction(
        rig=replace(current, captured=captured_weights(current, targets, W)),
        error_before_mm=before,
        error_after_mm=after,
        captured_before=captured_before,
    )
