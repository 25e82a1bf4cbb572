"""Expressions and subjects (§4): fitted meshes of one person sharing the template's topology."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from facesynth.camera_file import CameraSet
from facesynth.checks import as_array
from facesynth.errors import InputError
from facesynth.typing import F64

if TYPE_CHECKING:
    from facesynth.images import Photo

__all__ = ["Expression", "Subject"]


@dataclass(frozen=True, eq=False)
class Expression:
    """One captured expression.

    Attributes:
        name: e.g. ``"happy"``.
        vertices: (V, 3) float64 the fitted mesh (template topology).
        textures: material name -> (H, W, 3) float32 texture (``""`` for a single texture).
        cameras: the recovered cameras of its photographs, when it was built from photographs.
        photos: those photographs (for view-dependent rendering), when available.
    """

    name: str
    vertices: F64
    textures: Mapping[str, NDArray[np.float32]] = field(default_factory=dict)
    cameras: CameraSet | None = None
    photos: tuple[Photo, ...] = ()

    def __post_init__(self) -> None:
        if not self.name or not isinstance(self.name, str):
            raise InputError("expression: needs a non-empty name")
        v = as_array(self.vertices, f"expression {self.name!r}: vertices", ("V", 3), finite=True)
        object.__setattr__(self, "vertices", v)


@dataclass(frozen=True, eq=False)
class Subject:
    """The expressions of one person; all share one topology and one of them is the neutral.

    Attributes:
        name: the person's name.
        expressions: expression name -> Expression, in a fixed order (the order of weight rows).
        neutral: the name of the neutral expression.
    """

    name: str
    expressions: Mapping[str, Expression]
    neutral: str = "neutral"

    def __post_init__(self) -> None:
        if not self.expressions:
            raise InputError(f"subject {self.name!r}: has no expressions")
        for key, expr in self.expressions.items():
            if key != expr.name:
                raise InputError(
                    f"subject {self.name!r}: expression stored as {key!r} is named {expr.name!r}"
                )
        if self.neutral not in self.expressions:
            raise InputError(
                f"subject {self.name!r}: the neutral {self.neutral!r} is not among its expressions "
                f"{sorted(self.expressions)}"
            )
        counts = {e.vertices.shape[0] for e in self.expressions.values()}
        if len(counts) != 1:
            raise InputError(f"subject {self.name!r}: expressions differ in vertex count {sorted(counts)}")
        object.__setattr__(self, "expressions", dict(self.expressions))

    @property
    def names(self) -> list[str]:
        return list(self.expressions)

    @property
    def n_vertices(self) -> int:
        return int(next(iter(self.expressions.values())).vertices.shape[0])

    def index(self, name: str) -> int:
        """Row of expression ``name`` in weight matrices; raises listing the known names."""
        try:
            return self.names.index(name)
        except ValueError:
            raise InputError(
                f"subject {self.name!r} has no expression {name!r}; it has {self.names}"
            ) from None

    @cached_property
    def stacked(self) -> F64:
        """(E, V, 3) all expressions' vertices, in :attr:`names` order."""
        out = np.stack([e.vertices for e in self.expressions.values()])
        out.setflags(write=False)
        return out

    def require(self, names: list[str]) -> None:
        """Raise :class:`InputError` listing every name this subject lacks (retargeting, §6)."""
        missing = [n for n in names if n not in self.expressions]
        if missing:
            raise InputError(f"subject {self.name!r} lacks the expression(s) {missing}; it has {self.names}")
