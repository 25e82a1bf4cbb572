"""Annotation transfer between expressions (§5): the marks of one expression as the first guess
for another, refined by correlation search, each with a confidence.

"After a first expression has been modeled, the set of annotations can be used as an initial
guess for subsequent expressions. These guesses are automatically refined using standard
correlation-based search. Any resulting errors can be fixed up by hand." (§5.) Each marked
point (and each point of each drawn curve) is looked for in the new expression's photograph of
the same view, around its old position, by normalised cross-correlation with a patch of the old
photograph (:func:`facesynth.landmarks.ncc.match_points`). The correlation peak is the mark's
confidence. Marks below ``min_confidence`` (an expression changed the skin there too much, the
patch is featureless, or the point left the search window) are flagged for review and left out
of the transferred annotations rather than silently trusted.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from facesynth.annotations import Annotations, CurveAnnotation, ImageInfo
from facesynth.errors import InputError
from facesynth.landmarks.ncc import match_points
from facesynth.typing import F32, F64

__all__ = [
    "MIN_TRANSFER_CONFIDENCE",
    "TransferResult",
    "TransferredMark",
    "transfer_annotations",
    "transfer_window",
]

MIN_TRANSFER_CONFIDENCE = 0.7


def transfer_window(side_px: int) -> tuple[int, int]:
    """(half_size, search_px) of the correlation search for photographs whose longest side is
    ``side_px`` pixels: 1/85 and 1/40 of it, at least 6 and 8 (the project build's transfer
    stage; the same part of the face at any resolution)."""
    return max(6, round(side_px / 85)), max(8, round(side_px / 40))


@dataclass(frozen=True)
class TransferredMark:
    """One mark in one view after the search.

    Attributes:
        kind: ``"point"`` or ``"curve"``.
        index: the point's or curve's index in the source annotations.
        sample: the curve point's index along the drawn curve (0 for points).
        image: the view.
        confidence: correlation peak in [-1, 1] (-1: could not be searched).
        moved_px: distance from the old position.
        flagged: below the confidence threshold; left out, to be reviewed.
    """

    kind: Literal["point", "curve"]
    index: int
    sample: int
    image: str
    confidence: float
    moved_px: float
    flagged: bool


@dataclass(frozen=True)
class TransferResult:
    """The transferred annotations (flagged marks left out) and every mark's outcome."""

    annotations: Annotations
    marks: tuple[TransferredMark, ...]

    @property
    def flagged(self) -> tuple[TransferredMark, ...]:
        return tuple(m for m in self.marks if m.flagged)

    def review(self) -> list[dict[str, object]]:
        """The flagged marks as JSON-ready records."""
        return [
            {
                "kind": m.kind,
                "index": m.index,
                "sample": m.sample,
                "image": m.image,
                "confidence": round(m.confidence, 3),
            }
            for m in self.flagged
        ]


def transfer_annotations(
    source: Annotations,
    source_grays: Mapping[str, F32],
    target_grays: Mapping[str, F32],
    *,
    expression: str,
    target_images: Mapping[str, ImageInfo] | None = None,
    half_size: int = 12,
    search_px: int = 24,
    min_confidence: float = MIN_TRANSFER_CONFIDENCE,
) -> TransferResult:
    """Carry ``source``'s marks over to another expression photographed from the same views.

    Args:
        source: the annotated expression.
        source_grays, target_grays: view -> (H, W) float32 grey photographs of the old and the
            new expression (:func:`facesynth.landmarks.ncc.to_gray`).
        expression: the new expression's name.
        target_images: the new photographs' entries (paths, sizes); default: the source's.
        half_size, search_px: correlation patch half size and search radius (pixels).
        min_confidence: marks correlating less are flagged and left out.
    """
    views = list(source.images)
    missing = [v for v in views if v not in source_grays or v not in target_grays]
    if missing:
        raise InputError(f"transfer: no photograph for view(s) {missing} in both expressions")
    for v in views:
        if source_grays[v].shape != target_grays[v].shape:
            raise InputError(
                f"transfer: view {v!r} has photographs of different sizes "
                f"({source_grays[v].shape[::-1]} and {target_grays[v].shape[::-1]})"
            )
    images = dict(target_images) if target_images is not None else dict(source.images)
    if set(images) != set(views):
        raise InputError(f"target_images: expected the views {sorted(views)}, got {sorted(images)}")
    # Gather every mark per view, search them in one call per view.
    jobs: dict[str, list[tuple[Literal["point", "curve"], int, int, F64]]] = {v: [] for v in views}
    for i, p in enumerate(source.points):
        for v, xy in p.at.items():
            jobs[v].append(("point", i, 0, np.asarray(xy, dtype=np.float64)))
    for i, c in enumerate(source.curves):
        for v, xy in c.at.items():
            for j, q in enumerate(np.asarray(xy, dtype=np.float64)):
                jobs[v].append(("curve", i, j, q))
    found: dict[tuple[str, int, int, str], tuple[F64, float]] = {}
    marks: list[TransferredMark] = []
    for v, items in jobs.items():
        if not items:
            continue
        old = np.array([q for *_, q in items])
        m = match_points(source_grays[v], old, target_grays[v], old, half_size=half_size, search_px=search_px)
        for (kind, i, j, q), xy, score in zip(items, m.xy, m.score, strict=True):
            flagged = bool(score < min_confidence)
            marks.append(TransferredMark(kind, i, j, v, float(score), float(np.linalg.norm(xy - q)), flagged))
            if not flagged:
                found[(kind, i, j, v)] = (xy, float(score))
    points = []
    for i, p in enumerate(source.points):
        at = {v: found[("point", i, 0, v)][0] for v in p.at if ("point", i, 0, v) in found}
        if at:
            points.append(replace(p, at=at))
    curves = []
    for i, c in enumerate(source.curves):
        at = {}
        for v, xy in c.at.items():
            kept = [found[("curve", i, j, v)][0] for j in range(len(xy)) if ("curve", i, j, v) in found]
            if len(kept) >= 2:
                at[v] = np.array(kept)
        if at:
            curves.append(CurveAnnotation(polyline=c.polyline, at=at))
    ann = Annotations(expression=expression, images=images, points=tuple(points), curves=tuple(curves))
    return TransferResult(annotations=ann, marks=tuple(marks))
