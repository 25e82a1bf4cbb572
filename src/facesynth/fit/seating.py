"""The parts inside the head put back where the skin hides them after a fit (beyond the paper).

The RBF warp (§2.2) moves the teeth, the mouth's inside and the eyeballs' surroundings by
extrapolating what the targets on the skin say; the build (and ``facesynth fit``) then seats
them in this order: the teeth behind the lips (:func:`facesynth.fit.teeth.seat_teeth`), the
rest of the mouth's inside behind them (:func:`facesynth.fit.teeth.seat_mouth_inside`), the
lids over the eyeballs (:func:`facesynth.fit.eyelids.seat_eyelids`).
"""

from __future__ import annotations

from dataclasses import dataclass

from facesynth.fit.eyelids import LidSeating, seat_eyelids
from facesynth.fit.teeth import InsideSeating, TeethSeating, seat_mouth_inside, seat_teeth
from facesynth.template import Template
from facesynth.typing import F64

__all__ = ["Seated", "seat_inner_parts"]


@dataclass(frozen=True)
class Seated:
    """What :func:`seat_inner_parts` did, step by step; ``vertices`` is the result."""

    teeth: TeethSeating
    inside: InsideSeating
    lids: LidSeating

    @property
    def vertices(self) -> F64:
        """(V, 3) float64 the mesh with every part seated."""
        return self.lids.vertices


def seat_inner_parts(template: Template, vertices: F64) -> Seated:
    """Seat the teeth, the mouth's inside and the lids of a fitted mesh ((V, 3) float64,
    template topology), in that order."""
    teeth = seat_teeth(template, vertices)
    inside = seat_mouth_inside(template, teeth.vertices)
    return Seated(teeth=teeth, inside=inside, lids=seat_eyelids(template, inside.vertices))
