"""Colour consistency between photographs (the paper's first future-work item, §7).

Photographs of one face differ in exposure and white balance. Before blending, each photograph
k gets a per-channel gain and offset, ``c' = g_k c + o_k``, chosen so that where two photographs
both see a point well, their corrected colours agree in the least-squares sense. The reference
photograph (the one with the most total weight, usually the frontal one) keeps ``g = 1, o = 0``,
which fixes the overall colour; a weak prior holds every gain near 1 and offset near 0 so
photographs that overlap little stay as they are.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from facesynth.typing import F64

__all__ = ["colour_corrections"]

# Both photographs need at least this weight at a point for it to count as overlap.
OVERLAP_WEIGHT = 0.2
MAX_SAMPLES = 20000
PRIOR = 1e-3


def colour_corrections(names: Sequence[str], weights: F64, colours: F64) -> dict[str, tuple[F64, F64]]:
    """Gain and offset per photograph and channel.

    Args:
        names: (K,) photograph names.
        weights: (K, N) blend weights per point.
        colours: (K, N, 3) each photograph's colour per point.
    Returns:
        name -> (gain (3,), offset (3,)).
    """
    K = len(names)
    ref = int(np.argmax(weights.sum(axis=1)))
    rng = np.random.default_rng(0)
    rows: list[tuple[int, int, NDArray[np.int64]]] = []
    for a in range(K):
        for b in range(a + 1, K):
            both = np.nonzero((weights[a] > OVERLAP_WEIGHT) & (weights[b] > OVERLAP_WEIGHT))[0]
            if len(both) > MAX_SAMPLES:
                both = rng.choice(both, MAX_SAMPLES, replace=False)
            if len(both):
                rows.append((a, b, both))
    out = {n: (np.ones(3), np.zeros(3)) for n in names}
    if not rows:
        return out
    gains = np.ones((K, 3))
    offsets = np.zeros((K, 3))
    free = [k for k in range(K) if k != ref]
    col = {k: j for j, k in enumerate(free)}
    for ch in range(3):
        blocks_A, blocks_b = [], []
        for a, b, idx in rows:
            ca, cb = colours[a, idx, ch], colours[b, idx, ch]
            A = np.zeros((len(idx), 2 * len(free)))
            rhs = np.zeros(len(idx))
            # g_a ca + o_a - g_b cb - o_b = 0, with the reference's (g, o) = (1, 0) moved right.
            for k, c, sign in ((a, ca, 1.0), (b, cb, -1.0)):
                if k == ref:
                    rhs -= sign * c
                else:
                    A[:, 2 * col[k]] = sign * c
                    A[:, 2 * col[k] + 1] = sign
            blocks_A.append(A)
            blocks_b.append(rhs)
        A = np.vstack(blocks_A)
        rhs = np.concatenate(blocks_b)
        lam = np.sqrt(PRIOR * len(rhs))
        prior_A = lam * np.eye(2 * len(free))
        prior_b = lam * np.tile([1.0, 0.0], len(free))
        sol, *_ = np.linalg.lstsq(np.vstack([A, prior_A]), np.concatenate([rhs, prior_b]), rcond=None)
        for k in free:
            gains[k, ch], offsets[k, ch] = sol[2 * col[k]], sol[2 * col[k] + 1]
    return {n: (gains[k].copy(), offsets[k].copy()) for k, n in enumerate(names)}
