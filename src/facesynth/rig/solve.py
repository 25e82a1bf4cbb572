"""A captured or tracked shape's rig weights: bounded linear least squares on the rig's shapes
(weights in [0, 1], a small ridge so that shapes the data cannot tell apart share the motion
rather than cancel)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import lsq_linear

from facesynth.checks import as_array
from facesynth.errors import InputError
from facesynth.rig.model import PersonalRig
from facesynth.typing import F64

__all__ = ["WEIGHT_RIDGE", "WeightFit", "active", "solve_weights"]

# The ridge on each weight, relative to that shape's squared motion at full weight over the
# vertices used: it keeps the solve unique where two shapes move the same vertices alike. It
# also shares a shape's motion out to the shapes that move the same vertices: 1e-3 gave a
# pucker 0.98 of its weight and 0.03 to the funnel and the presses; 1e-5 gives 0.999.
WEIGHT_RIDGE = 1e-5


@dataclass(frozen=True)
class WeightFit:
    """Weights of one shape.

    Attributes:
        weights: shape name -> weight in [0, 1].
        rms_cm: the root mean square distance, over the vertices used, from the target to the
            rig's blend with those weights.
    """

    weights: dict[str, float]
    rms_cm: float

    def vector(self, rig: PersonalRig) -> F64:
        return rig.weight_vector(self.weights)


def solve_weights(
    rig: PersonalRig,
    target: ArrayLike,
    vertices: ArrayLike,
    *,
    ridge: float = WEIGHT_RIDGE,
    shapes: tuple[str, ...] | None = None,
) -> WeightFit:
    """The weights ``w`` in [0, 1] minimising ``|sum_s w_s deltas_s - (target - neutral)|^2 +
    ridge sum_s |deltas_s|^2 w_s^2`` over ``vertices`` (each shape's ridge relative to its own
    squared motion there).

    Args:
        target: (V, 3) the shape to explain, aligned with the rig's neutral.
        vertices: (n,) int vertex ids to measure over (e.g. the template's narrow face).
        shapes: the rig's shapes to use (default all); the others stay 0.
    Raises:
        InputError: a target of the wrong shape, no vertices, an unknown shape, a negative ridge.
    """
    t = as_array(target, "target", rig.neutral.shape, finite=True)
    ids = np.asarray(vertices, dtype=np.int64).reshape(-1)
    if ids.size == 0 or ids.min() < 0 or ids.max() >= rig.n_vertices:
        raise InputError(f"vertices: expected vertex ids in [0, {rig.n_vertices}), got {ids.size} ids")
    if ridge < 0 or not np.isfinite(ridge):
        raise InputError(f"ridge: expected a non-negative number, got {ridge!r}")
    use = list(range(len(rig.names))) if shapes is None else [_index(rig, s) for s in shapes]
    A = rig.deltas[use][:, ids].reshape(len(use), -1).T  # (3n, S)
    b = (t - rig.neutral)[ids].ravel()
    # Each shape's ridge relative to its own motion over the vertices: a shape that moves
    # little (a blink) is held no more than one that moves much (the jaw).
    own = np.maximum(np.sum(A * A, axis=0), 1e-12)
    # The same problem through its normal equations (S unknowns, thousands of rows).
    G = A.T @ A + np.diag(ridge * own)
    U = np.linalg.cholesky(G + 1e-12 * float(own.mean()) * np.eye(len(use))).T
    w = lsq_linear(U, np.linalg.solve(U.T, A.T @ b), bounds=(0.0, 1.0), method="bvls").x
    full = np.zeros(len(rig.names))
    full[use] = w
    resid = A @ w - b
    rms = float(np.sqrt(np.mean(np.sum(resid.reshape(-1, 3) ** 2, axis=1))))
    return WeightFit(weights=dict(zip(rig.names, (float(x) for x in full), strict=True)), rms_cm=rms)


def _index(rig: PersonalRig, name: str) -> int:
    try:
        return rig.names.index(name)
    except ValueError:
        raise InputError(f"shapes: the rig has no shape {name!r}") from None


def active(weights: NDArray[np.float64], threshold: float = 0.05) -> NDArray[np.bool_]:
    """Which weights count as active (above ``threshold``)."""
    out: NDArray[np.bool_] = np.asarray(weights) > threshold
    return out
