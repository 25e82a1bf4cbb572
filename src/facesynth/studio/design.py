"""The design panel's state (§4): global sliders, the six regional sliders, painted weights.

``PROJECT/design.json`` (``facesynth/design@1``) holds the mode and the sliders::

    {"format": "facesynth/design@1", "mode": "regional",
     "global": {"smile": 0.4}, "regional": {"eyes_left": {"smile": 1.0}},
     "rig": {"jawOpen": 0.3}}

(``rig``: the person's rig's 52 ARKit sliders, issue 16; the ``rig`` mode draws the rig at them,
textured by the captured expressions as the weights come near theirs)

and ``PROJECT/design_paint.npz`` the painted weights over the subject's expressions in its order
(``names`` in design.json), stored sparsely: ``vertices`` (n,) that differ from the neutral and
their ``weights`` (E, n) (a stroke touches a few hundred vertices; the whole (E, V) array is
megabytes). Both are written atomically after every change. The
weights the browser renders are computed here, by the library (``weight_column``,
``regional_weights``, ``PaintCanvas``), never in the browser.
"""

from __future__ import annotations

import io
import math
import threading
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from facesynth.errors import InputError
from facesynth.fileio import atomic_write_bytes
from facesynth.project.layout import ProjectFiles
from facesynth.typing import F64

__all__ = ["DESIGN_FORMAT", "MODES", "PaintSession", "design_weights", "rig_pose", "validate_design"]

DESIGN_FORMAT = "facesynth/design@1"
MODES = ("global", "regional", "paint", "rig")


def _sliders(value: object, names: list[str], where: str) -> dict[str, float]:
    if not isinstance(value, dict):
        raise InputError(f"{where}: expected an object expression -> weight")
    out: dict[str, float] = {}
    for k, v in value.items():
        if k not in names:
            raise InputError(f"{where}: unknown expression {k!r} (the subject has {names})")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise InputError(f"{where}.{k}: expected a finite number, got {v!r}")
        out[k] = float(v)
    return out


def validate_design(doc: object, names: list[str]) -> dict[str, Any]:
    """The design document, checked field by field against the subject's expression ``names``."""
    from facesynth.expression.regions import REGIONS

    if not isinstance(doc, dict):
        raise InputError("design: expected a JSON object")
    mode = doc.get("mode", "global")
    if mode not in MODES:
        raise InputError(f"design.mode: expected one of {list(MODES)}, got {mode!r}")
    regional = doc.get("regional", {})
    if not isinstance(regional, dict):
        raise InputError("design.regional: expected an object region -> {expression: weight}")
    unknown = [r for r in regional if r not in REGIONS]
    if unknown:
        raise InputError(f"design.regional: unknown region(s) {unknown}; the regions are {list(REGIONS)}")
    return {
        "format": DESIGN_FORMAT,
        "mode": mode,
        "names": names,
        "global": _sliders(doc.get("global", {}), names, "design.global"),
        "regional": {r: _sliders(v, names, f"design.regional.{r}") for r, v in regional.items()},
        "rig": _rig_sliders(doc.get("rig", {})),
    }


def _rig_sliders(value: object) -> dict[str, float]:
    from facesynth.rig import ARKIT_NAMES

    if not isinstance(value, dict):
        raise InputError("design.rig: expected an object ARKit shape -> weight")
    out: dict[str, float] = {}
    for k, v in value.items():
        if k not in ARKIT_NAMES:
            raise InputError(f"design.rig: {k!r} is not one of ARKit's 52 shape names")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (0.0 <= v <= 1.0):
            raise InputError(f"design.rig.{k}: expected a weight in [0, 1], got {v!r}")
        out[k] = float(v)
    return out


def rig_pose(design: dict[str, Any], rig: Any) -> tuple[F64, dict[str, float]]:
    """(V, 3) the rig posed by the design's ARKit sliders and its ICT weights (raises
    InputError without a rig)."""
    from facesynth.rig import arkit_weights_to_ict

    if rig is None:
        raise InputError("design.mode: 'rig' needs the project's rig (run facesynth rig)")
    weights = arkit_weights_to_ict(design["rig"], rig.names)
    vertices: F64 = rig.vertices(weights)
    return vertices, weights


def design_weights(
    design: dict[str, Any], subject: Any, template: Any, paint: F64 | None, rig: Any = None
) -> F64:
    """(E, V) per-vertex weights of the design in its mode (§4, §4.1, §4.2; in the rig mode the
    captured expressions' texture shares, :func:`facesynth.rig.render.texture_weights`)."""
    from facesynth.expression import global_weights
    from facesynth.expression.regions import regional_weights

    if design["mode"] == "rig":
        from facesynth.rig.render import texture_weights

        _, weights = rig_pose(design, rig)
        shares = texture_weights(rig, subject, weights)
        return np.repeat(shares[:, None], subject.n_vertices, axis=1)
    if design["mode"] == "regional":
        return regional_weights(subject, template, design["regional"])
    if design["mode"] == "paint" and paint is not None:
        return paint
    return global_weights(subject, design["global"])


class PaintSession:
    """The painted weights of one subject, with the library's undo/redo, saved after each change."""

    def __init__(self, root: Path, subject: Any) -> None:
        from facesynth.expression import PaintCanvas

        self.path = ProjectFiles(root).design_paint
        self.names = list(subject.names)
        start = None
        if self.path.is_file():
            try:
                with np.load(self.path, allow_pickle=False) as saved:
                    ids, cols = saved["vertices"], saved["weights"]
                    if cols.shape == (len(subject.names), len(ids)) and (
                        len(ids) == 0 or (ids.min() >= 0 and ids.max() < subject.n_vertices)
                    ):
                        start = np.zeros((len(subject.names), subject.n_vertices))
                        start[subject.index(subject.neutral)] = 1.0
                        start[:, ids] = cols
            except (OSError, ValueError, KeyError):
                start = None  # unreadable: start afresh, the file is replaced at the next stroke
        self.canvas = PaintCanvas.start(subject, start)
        self.neutral_row = subject.index(subject.neutral)
        self.lock = threading.Lock()

    def save(self) -> None:
        W = self.canvas.weights
        neutral = np.zeros(len(W))
        neutral[self.neutral_row] = 1.0
        ids = np.nonzero(np.any(neutral[:, None] != W, axis=0))[0].astype(np.int32)
        buf = io.BytesIO()
        np.savez(buf, vertices=ids, weights=W[:, ids])
        atomic_write_bytes(self.path, buf.getvalue())

    def stroke(self, doc: object) -> tuple[NDArray[np.int64], F64]:
        """Apply a brush ``{"centre": [x, y, z], "radius": cm, "expression": name,
        "opacity": 0..1, "falloff": "smooth"}``; returns (touched vertex ids, their (E, n) weights)."""
        from facesynth.expression import Brush

        if not isinstance(doc, dict):
            raise InputError("paint: expected a JSON object")
        centre = doc.get("centre")
        if not (
            isinstance(centre, list)
            and len(centre) == 3
            and all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in centre)
        ):
            raise InputError("paint.centre: expected [x, y, z] (cm, template frame)")
        expression = doc.get("expression")
        if expression not in self.names:
            raise InputError(f"paint.expression: expected one of {self.names}, got {expression!r}")
        sizes = {"radius": 1.5, "opacity": 0.5}  # defaults
        for key, default in sizes.items():
            v = doc.get(key, default)
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise InputError(f"paint.{key}: expected a number, got {v!r}")
            sizes[key] = float(v)
        brush = Brush(
            centre=(float(centre[0]), float(centre[1]), float(centre[2])),
            radius=sizes["radius"],
            expression=str(expression),
            opacity=sizes["opacity"],
            falloff=doc.get("falloff", "smooth"),
        )
        with self.lock:
            self.canvas.stroke(brush)
            self.save()
            idx = self.canvas.last_stroke
            return idx, self.canvas.weights[:, idx].copy()

    def step(self, which: str) -> bool:
        with self.lock:
            ok = self.canvas.undo() if which == "undo" else self.canvas.redo()
            if ok:
                self.save()
            return ok

    def reset(self) -> None:
        from facesynth.expression import PaintCanvas

        with self.lock:
            self.canvas = PaintCanvas.start(self.canvas.subject)
            self.save()
