"""Blending expressions (§4): global, multiway and localized (per-vertex) blends.

A blend is a weight per expression per vertex, ``W`` (E, V), each column summing to 1, so the
blended mesh is ``x_v = sum_e W[e, v] x_{e, v}`` (§4: "a convex combination"; weights outside
[0, 1] extrapolate, §4). A global blend uses the same column everywhere; a localized one varies
it over the face (§4.1); the weights are always over the original expressions, so geometry and
textures blend the same way and any blend can be painted over (§4.2).

Weights given by name are completed by the neutral: ``{"happy": 0.5}`` is half happy, half
neutral, and ``{}`` is the neutral.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from facesynth.errors import InputError
from facesynth.expression import _kernel
from facesynth.expression.model import Subject
from facesynth.typing import F64

__all__ = ["blend_vertices", "global_weights", "weight_column"]


def weight_column(subject: Subject, weights: Mapping[str, float]) -> F64:
    """(E,) weights over the subject's expressions, the neutral taking ``1 - sum(weights)``."""
    col = np.zeros(len(subject.names))
    for name, w in weights.items():
        if not np.isfinite(w):
            raise InputError(f"weights: {name!r} must be a finite number, got {w}")
        col[subject.index(name)] += float(w)
    col[subject.index(subject.neutral)] += 1.0 - float(sum(weights.values()))
    return col


def global_weights(subject: Subject, weights: Mapping[str, float]) -> F64:
    """(E, V) the same :func:`weight_column` at every vertex."""
    col = weight_column(subject, weights)
    return np.repeat(col[:, None], subject.n_vertices, axis=1)


def blend_vertices(subject: Subject, weights: F64) -> F64:
    """(V, 3) blended mesh ``x_v = sum_e W[e, v] x_{e, v}`` for (E, V) or (E,) weights."""
    W = np.asarray(weights, dtype=np.float64)
    X = subject.stacked
    if W.ndim == 1:
        if W.shape != (X.shape[0],):
            raise InputError(f"weights: expected {X.shape[0]} values, got {W.shape}")
        out: F64 = np.tensordot(W, X, axes=1)
        return out
    if W.shape != X.shape[:2]:
        raise InputError(f"weights: expected shape {X.shape[:2]} (expressions, vertices), got {W.shape}")
    return _kernel.blend(np.ascontiguousarray(W), X)
