"""Painting expressions onto the face (§4.2), with undo and redo."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from facesynth.checks import as_array
from facesynth.errors import InputError
from facesynth.expression.model import Subject
from facesynth.typing import F64

__all__ = ["Brush", "PaintCanvas"]

Falloff = Literal["smooth", "linear", "constant"]


@dataclass(frozen=True)
class Brush:
    """A stroke's brush: adds ``expression`` to the weights around a surface point.

    Attributes:
        centre: (3,) surface point (template frame).
        radius: reach in world units (cm).
        expression: the expression painted in.
        opacity: at the centre, the fraction of the weights moved toward the expression, [0, 1].
        falloff: how the opacity fades to 0 at the radius.
    """

    centre: tuple[float, float, float]
    radius: float
    expression: str
    opacity: float = 0.5
    falloff: Falloff = "smooth"

    def __post_init__(self) -> None:
        if not (np.isfinite(self.radius) and self.radius > 0):
            raise InputError(f"brush radius: expected a positive length, got {self.radius}")
        if not 0.0 <= self.opacity <= 1.0:
            raise InputError(f"brush opacity: expected a value in [0, 1], got {self.opacity}")
        if self.falloff not in ("smooth", "linear", "constant"):
            raise InputError(f"brush falloff: expected smooth, linear or constant, got {self.falloff!r}")

    def alpha(self, distance: F64) -> F64:
        """Per-vertex opacity at the given distances from the centre."""
        t = np.clip(np.asarray(distance, dtype=np.float64) / self.radius, 0.0, 1.0)
        if self.falloff == "constant":
            fade = (t < 1.0).astype(np.float64)
        elif self.falloff == "linear":
            fade = 1.0 - t
        else:
            fade = 1.0 - t * t * (3.0 - 2.0 * t)
        out: F64 = self.opacity * fade
        return out


@dataclass(eq=False)
class PaintCanvas:
    """Per-vertex weights over a subject's expressions that strokes edit.

    A stroke blends each touched column toward the painted expression's unit column,
    ``W[:, v] <- (1 - a_v) W[:, v] + a_v e_k``, so columns keep summing to 1 and stay convex if
    they were. Undo and redo restore the touched columns bit for bit.

    Attributes:
        subject: whose expressions the rows are.
        positions: (V, 3) where the vertices are for the brush (usually the neutral mesh).
        weights: (E, V) current weights.
    """

    subject: Subject
    positions: F64
    weights: F64
    _undo: list[tuple[NDArray[np.int64], F64]] = field(default_factory=list, repr=False)
    _redo: list[tuple[NDArray[np.int64], F64]] = field(default_factory=list, repr=False)

    @classmethod
    def start(cls, subject: Subject, weights: ArrayLike | None = None) -> PaintCanvas:
        """A canvas on the neutral mesh, starting from ``weights`` (default: all neutral)."""
        E, V = len(subject.names), subject.n_vertices
        if weights is None:
            W = np.zeros((E, V))
            W[subject.index(subject.neutral)] = 1.0
        else:
            W = as_array(weights, "weights", (E, V), copy=True)
        return cls(subject, subject.expressions[subject.neutral].vertices, W)

    def stroke(self, brush: Brush) -> int:
        """Apply one stroke; returns how many vertices it touched. Every stroke is one undo step,
        even one that touched nothing (so undo always takes back the last stroke made)."""
        k = self.subject.index(brush.expression)
        d = np.linalg.norm(self.positions - np.asarray(brush.centre, dtype=np.float64), axis=1)
        touched = np.nonzero(d < brush.radius)[0]
        a = brush.alpha(d[touched])
        touched, a = touched[a > 0], a[a > 0]
        self._undo.append((touched, self.weights[:, touched].copy()))
        self._redo.clear()
        cols = (1.0 - a) * self.weights[:, touched]
        cols[k] += a
        self.weights[:, touched] = cols
        return len(touched)

    @property
    def last_stroke(self) -> NDArray[np.int64]:
        """Vertex ids the last stroke touched (empty when there is none to undo)."""
        return self._undo[-1][0] if self._undo else np.zeros(0, dtype=np.int64)

    def undo(self) -> bool:
        """Take back the last stroke; False when there is none."""
        if not self._undo:
            return False
        idx, old = self._undo.pop()
        self._redo.append((idx, self.weights[:, idx].copy()))
        self.weights[:, idx] = old
        return True

    def redo(self) -> bool:
        """Apply again the last undone stroke; False when there is none."""
        if not self._redo:
            return False
        idx, new = self._redo.pop()
        self._undo.append((idx, self.weights[:, idx].copy()))
        self.weights[:, idx] = new
        return True
