"""Colour consistency between photographs (the paper's first future-work item, §7).

Photographs of one face differ in exposure and white balance. Before blending, each photograph
k gets a per-channel gain, ``c' = g_k c``, chosen so that where two photographs both see a
point well, their corrected colours agree. The gains' geometric mean, weighted by how much of
the surface each photograph textures, is 1, which fixes the overall colour: the texture's
exposure is the photographs' average, and it changes smoothly with the geometry. (Fixing one
reference photograph's gain at 1 instead made the whole texture jump by the photographs'
exposure difference, 5 % on UTwente, whenever a small change of the mesh made another
photograph the one with the most weight.) A weak prior holds every gain near 1, so a
photograph that overlaps little keeps its colours relative to the others'.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from facesynth.typing import F64

__all__ = ["colour_corrections"]

# Both photographs need at least this weight at a point for it to count as overlap.
OVERLAP_WEIGHT = 0.2
PRIOR = 1e-3
# Pairs overlapping at fewer points than this are not compared.
MIN_OVERLAP = 50
# Overlaps darker than this (linear colour) in a channel are not compared in it.
MIN_MEAN = 1e-3


def colour_corrections(names: Sequence[str], weights: F64, colours: F64) -> dict[str, tuple[F64, F64]]:
    """Gain per photograph and channel (offsets zero), from the mean colours of the overlaps.

    Exposure and white balance scale colours: for each pair of photographs that both see
    points well, ``g_a mean_a = g_b mean_b`` over their overlap, in logarithms, solved in least
    squares over all pairs (each weighted by its overlap's size) with a weak prior at 1, then
    scaled so that their geometric mean, weighted by each photograph's total weight, is 1.
    Means, not point-by-point agreement: photographs out of register by a few pixels disagree
    point by point, and a least-squares fit of gains and
    offsets to the colours there shrinks the gains (regression dilution: gains of 0.24-0.7 and
    offsets of +0.2 measured on the LPS builds of benchmarks/accuracy_many_views.py, halving
    the texture's contrast), while the overlap's mean colour does not depend on the register.

    Args:
        names: (K,) photograph names.
        weights: (K, N) blend weights per point.
        colours: (K, N, 3) each photograph's colour per point.
    Returns:
        name -> (gain (3,), offset (3,)).
    """
    K = len(names)
    pairs: list[tuple[int, int, int, F64, F64]] = []  # a, b, overlap size, mean_a, mean_b
    for a in range(K):
        for b in range(a + 1, K):
            both = np.nonzero((weights[a] > OVERLAP_WEIGHT) & (weights[b] > OVERLAP_WEIGHT))[0]
            if len(both) < MIN_OVERLAP:
                continue
            pairs.append((a, b, len(both), colours[a, both].mean(0), colours[b, both].mean(0)))
    out = {n: (np.ones(3), np.zeros(3)) for n in names}
    if not pairs:
        return out
    # Every photograph's log-gain is unknown, each held weakly at 0 (no photograph is special);
    # the pairs fix their differences, the normalisation below their common level.
    gains = np.ones((K, 3))
    lam = np.sqrt(PRIOR * sum(p[2] for p in pairs))
    for ch in range(3):
        rows, rhs = [lam * np.eye(K)], [np.zeros(K)]
        for a, b, n, mean_a, mean_b in pairs:
            if min(mean_a[ch], mean_b[ch]) < MIN_MEAN:
                continue  # a black overlap says nothing about a gain
            row = np.zeros((1, K))
            row[0, a], row[0, b] = 1.0, -1.0
            rows.append(np.sqrt(n) * row)
            rhs.append(np.sqrt(n) * np.array([np.log(mean_b[ch]) - np.log(mean_a[ch])]))
        log_g, *_ = np.linalg.lstsq(np.vstack(rows), np.concatenate(rhs), rcond=None)
        gains[:, ch] = np.exp(log_g)
    share = weights.sum(axis=1)
    share = share / share.sum() if share.sum() > 0 else np.full(K, 1.0 / K)
    gains /= np.exp(share @ np.log(gains))
    return {n: (gains[k].copy(), np.zeros(3)) for k, n in enumerate(names)}
