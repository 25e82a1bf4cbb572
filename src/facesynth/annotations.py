"""``facesynth/annotations@1``: the marked photographs of one expression.

An annotations document lists the photographs (size and a rough view hint each), the marked
feature points (a template vertex and its pixel position in the images where it is visible) and
drawn curves (a template feature polyline traced in an image). See DESIGN.md, "File formats".
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from facesynth.errors import AnnotationError
from facesynth.fileio import atomic_write_json, check_format, read_versioned_json

__all__ = [
    "ANNOTATIONS_FORMAT",
    "Annotations",
    "CurveAnnotation",
    "ImageInfo",
    "PointAnnotation",
    "load_annotations",
    "save_annotations",
]

ANNOTATIONS_FORMAT = "facesynth/annotations@1"
PointUse = Literal["pose", "refine"]
_USES = ("pose", "refine")


@dataclass(frozen=True)
class ImageInfo:
    """One photograph of the expression.

    Attributes:
        name: the image's key in the document (also the camera's name).
        width, height: size in pixels.
        azimuth_deg, elevation_deg: rough view hint (DESIGN.md, "View hint").
        path: image file relative to the annotations file, or None (synthetic scenes).
        focal_px: known focal length in pixels (EXIF, calibration), or None when unknown.
    """

    name: str
    width: int
    height: int
    azimuth_deg: float = 0.0
    elevation_deg: float = 0.0
    path: str | None = None
    focal_px: float | None = None

    def contains(self, x: float, y: float) -> bool:
        """Whether pixel ``(x, y)`` lies inside the image (pixel centres at integer coordinates)."""
        return -0.5 <= x <= self.width - 0.5 and -0.5 <= y <= self.height - 0.5


@dataclass(frozen=True)
class PointAnnotation:
    """A template vertex marked in some of the images.

    Attributes:
        vertex: template vertex id.
        at: image name -> (2,) float64 pixel position.
        use: ``"pose"`` (pose recovery and the first fit) or ``"refine"`` (§2.3, cameras fixed).
        label: optional human-readable name.
    """

    vertex: int
    at: Mapping[str, NDArray[np.float64]]
    use: PointUse = "pose"
    label: str | None = None


@dataclass(frozen=True)
class CurveAnnotation:
    """A template feature polyline traced in some images: image name -> (N, 2) float64 points."""

    polyline: str
    at: Mapping[str, NDArray[np.float64]]


@dataclass(frozen=True)
class Annotations:
    """The marked photographs of one expression; validated on construction.

    Attributes:
        expression: the expression's name.
        images: image name -> ImageInfo, in document order.
        points: marked points, each vertex at most once.
        curves: traced curves.
        base_dir: the folder image paths are relative to (the JSON file's folder), if known.
    """

    expression: str
    images: Mapping[str, ImageInfo]
    points: tuple[PointAnnotation, ...] = ()
    curves: tuple[CurveAnnotation, ...] = ()
    base_dir: Path | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "points", tuple(self.points))
        object.__setattr__(self, "curves", tuple(self.curves))
        self._validate()

    def _validate(self) -> None:
        if not self.images:
            raise AnnotationError("images: the document lists no images")
        for name, info in self.images.items():
            if name != info.name:
                raise AnnotationError(f"images.{name}: entry is named {info.name!r}")
            if info.width <= 0 or info.height <= 0:
                raise AnnotationError(f"images.{name}: size must be positive, got {info.width}x{info.height}")
            for attr in ("azimuth_deg", "elevation_deg"):
                if not math.isfinite(getattr(info, attr)):
                    raise AnnotationError(f"images.{name}.{attr}: expected a finite number")
            if info.focal_px is not None and not (math.isfinite(info.focal_px) and info.focal_px > 0):
                raise AnnotationError(
                    f"images.{name}.focal_px: expected a positive number, got {info.focal_px}"
                )
        seen: dict[int, int] = {}
        for i, pt in enumerate(self.points):
            where = f"points[{i}] (vertex {pt.vertex})"
            if pt.vertex < 0:
                raise AnnotationError(f"{where}: vertex id must be non-negative")
            if pt.vertex in seen:
                raise AnnotationError(
                    f"{where}: duplicate point: vertex {pt.vertex} is already marked by "
                    f"points[{seen[pt.vertex]}]"
                )
            seen[pt.vertex] = i
            if pt.use not in _USES:
                raise AnnotationError(f"{where}.use: expected 'pose' or 'refine', got {pt.use!r}")
            for image, xy in pt.at.items():
                self._check_xy(f"{where}.at.{image}", image, np.asarray(xy).reshape(1, 2))
        for i, curve in enumerate(self.curves):
            for image, xy in curve.at.items():
                arr = np.asarray(xy)
                if arr.ndim != 2 or arr.shape[1] != 2 or len(arr) < 2:
                    raise AnnotationError(
                        f"curves[{i}] ({curve.polyline}).at.{image}: expected at least 2 [x, y] points"
                    )
                self._check_xy(f"curves[{i}] ({curve.polyline}).at.{image}", image, arr)

    def _check_xy(self, where: str, image: str, xy: NDArray[np.float64]) -> None:
        info = self.images.get(image)
        if info is None:
            raise AnnotationError(f"{where}: unknown image {image!r} (images are {sorted(self.images)})")
        if not np.all(np.isfinite(xy)):
            raise AnnotationError(f"{where}: coordinates must be finite numbers, got {xy.tolist()}")
        for x, y in xy:
            if not info.contains(float(x), float(y)):
                raise AnnotationError(
                    f"{where}: ({x:g}, {y:g}) lies outside image {image!r} ({info.width}x{info.height})"
                )

    def check_vertices(self, n_vertices: int) -> None:
        """Raise :class:`AnnotationError` if a point names a vertex outside ``[0, n_vertices)``."""
        for i, pt in enumerate(self.points):
            if not 0 <= pt.vertex < n_vertices:
                raise AnnotationError(
                    f"points[{i}]: vertex {pt.vertex} out of range: the template has {n_vertices} vertices"
                )

    def points_for(self, use: PointUse) -> tuple[PointAnnotation, ...]:
        """The points with the given ``use``."""
        return tuple(p for p in self.points if p.use == use)

    def image_path(self, name: str) -> Path | None:
        """Absolute path of image ``name``'s file, or None if it has none."""
        info = self.images[name]
        if info.path is None:
            return None
        p = Path(info.path)
        return p if p.is_absolute() or self.base_dir is None else self.base_dir / p

    # -- JSON ---------------------------------------------------------------------------------

    def to_json(self) -> dict[str, Any]:
        images: dict[str, Any] = {}
        for name, info in self.images.items():
            entry: dict[str, Any] = {"width": info.width, "height": info.height}
            if info.path is not None:
                entry["path"] = info.path
            entry["azimuth_deg"] = info.azimuth_deg
            entry["elevation_deg"] = info.elevation_deg
            if info.focal_px is not None:
                entry["focal_px"] = info.focal_px
            images[name] = entry
        points = []
        for pt in self.points:
            p: dict[str, Any] = {"vertex": pt.vertex}
            if pt.label is not None:
                p["label"] = pt.label
            p["use"] = pt.use
            p["at"] = {k: [float(c) for c in np.asarray(v)] for k, v in pt.at.items()}
            points.append(p)
        curves = [
            {
                "polyline": c.polyline,
                "at": {k: np.asarray(v, dtype=float).tolist() for k, v in c.at.items()},
            }
            for c in self.curves
        ]
        return {
            "format": ANNOTATIONS_FORMAT,
            "expression": self.expression,
            "images": images,
            "points": points,
            "curves": curves,
        }

    @classmethod
    def from_json(cls, doc: object, where: str = "annotations", base_dir: Path | None = None) -> Annotations:
        """Parse and validate an annotations document; errors name the offending field."""
        check_format(doc, ANNOTATIONS_FORMAT, where)
        assert isinstance(doc, dict)
        try:
            return _parse(doc, base_dir)
        except AnnotationError as exc:
            raise AnnotationError(f"{where}: {exc}") from None


def _number(value: object, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise AnnotationError(f"{where}: expected a number, got {value!r}")
    return float(value)


def _xy_array(value: object, where: str, shape: tuple[int, ...]) -> NDArray[np.float64]:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise AnnotationError(f"{where}: expected numbers, got {value!r}") from None
    if len(shape) == 1 and arr.shape != shape:
        raise AnnotationError(f"{where}: expected [x, y], got {value!r}")
    return arr


def _parse(doc: dict[str, Any], base_dir: Path | None) -> Annotations:
    images_doc = doc.get("images")
    if not isinstance(images_doc, dict):
        raise AnnotationError("images: expected an object of image entries")
    images: dict[str, ImageInfo] = {}
    for name, entry in images_doc.items():
        if not isinstance(entry, dict):
            raise AnnotationError(f"images.{name}: expected an object")
        for key in ("width", "height"):
            if key not in entry:
                raise AnnotationError(f"images.{name}: missing {key!r}")
        width = _number(entry["width"], f"images.{name}.width")
        height = _number(entry["height"], f"images.{name}.height")
        if width != int(width) or height != int(height):
            raise AnnotationError(f"images.{name}: width and height must be whole pixels")
        focal = entry.get("focal_px")
        path = entry.get("path")
        if path is not None and not isinstance(path, str):
            raise AnnotationError(f"images.{name}.path: expected a string")
        images[str(name)] = ImageInfo(
            name=str(name),
            width=int(width),
            height=int(height),
            azimuth_deg=_number(entry.get("azimuth_deg", 0.0), f"images.{name}.azimuth_deg"),
            elevation_deg=_number(entry.get("elevation_deg", 0.0), f"images.{name}.elevation_deg"),
            path=path,
            focal_px=None if focal is None else _number(focal, f"images.{name}.focal_px"),
        )
    points: list[PointAnnotation] = []
    for i, p in enumerate(doc.get("points") or []):
        if not isinstance(p, dict) or "vertex" not in p:
            raise AnnotationError(f"points[{i}]: expected an object with a 'vertex'")
        vertex = p["vertex"]
        if isinstance(vertex, bool) or not isinstance(vertex, int):
            raise AnnotationError(f"points[{i}].vertex: expected an integer vertex id, got {vertex!r}")
        at_doc = p.get("at") or {}
        if not isinstance(at_doc, dict):
            raise AnnotationError(f"points[{i}].at: expected an object image -> [x, y]")
        at = {str(k): _xy_array(v, f"points[{i}].at.{k}", (2,)) for k, v in at_doc.items()}
        label = p.get("label")
        points.append(
            PointAnnotation(
                vertex=vertex,
                at=at,
                use=p.get("use", "pose"),
                label=None if label is None else str(label),
            )
        )
    curves: list[CurveAnnotation] = []
    for i, c in enumerate(doc.get("curves") or []):
        if not isinstance(c, dict) or not isinstance(c.get("polyline"), str):
            raise AnnotationError(f"curves[{i}]: expected an object with a 'polyline' name")
        at_doc = c.get("at") or {}
        if not isinstance(at_doc, dict):
            raise AnnotationError(f"curves[{i}].at: expected an object image -> [[x, y], ...]")
        at = {str(k): _xy_array(v, f"curves[{i}].at.{k}", (-1, 2)) for k, v in at_doc.items()}
        curves.append(CurveAnnotation(polyline=c["polyline"], at=at))
    expression = doc.get("expression", "neutral")
    if not isinstance(expression, str) or not expression:
        raise AnnotationError("expression: expected a non-empty name")
    return Annotations(
        expression=expression,
        images=images,
        points=tuple(points),
        curves=tuple(curves),
        base_dir=base_dir,
    )


def load_annotations(path: str | os.PathLike[str]) -> Annotations:
    """Read and validate a ``facesynth/annotations@1`` file.

    Raises:
        FormatError: not JSON, or another format or version.
        AnnotationError: inconsistent content; the message names the field.
    """
    p = Path(path)
    doc = read_versioned_json(p, ANNOTATIONS_FORMAT)
    return Annotations.from_json(doc, where=str(p), base_dir=p.parent.resolve())


def save_annotations(path: str | os.PathLike[str], annotations: Annotations) -> None:
    """Write annotations atomically."""
    atomic_write_json(path, annotations.to_json())
