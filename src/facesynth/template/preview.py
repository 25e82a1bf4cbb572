"""A quick picture of the template with its feature polylines, for a person to check them."""

from __future__ import annotations

import io
import itertools
import os
from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray
from PIL import Image, ImageDraw

from facesynth.fileio import atomic_write_bytes
from facesynth.rotation import view_rotation
from facesynth.template.model import Template
from facesynth.typing import F64

__all__ = ["render_polylines"]

COLOURS = [
    (230, 25, 75), (60, 180, 75), (255, 225, 25), (0, 130, 200), (245, 130, 48), (145, 30, 180),
    (70, 240, 240), (240, 50, 230), (210, 245, 60), (250, 190, 212), (0, 128, 128), (220, 190, 255),
    (170, 110, 40), (128, 0, 0), (170, 255, 195), (128, 128, 0),
]  # fmt: skip


def _view(
    template: Template, vertices: F64, azimuth_deg: float, size: int
) -> tuple[Image.Image, F64, NDArray[np.bool_]]:
    """Flat-shaded orthographic view of the face and head parts (painter's algorithm)."""
    R = view_rotation(azimuth_deg, 0.0)
    stop = template.parts["head_and_neck"][1]
    tri = template.triangles[template.triangles.max(axis=1) < stop]
    cam = vertices @ R.T
    lo, hi = cam[:stop, :2].min(axis=0), cam[:stop, :2].max(axis=0)
    scale = 0.92 * size / float(np.max(hi - lo))
    xy = (cam[:, :2] - (lo + hi) / 2) * scale + size / 2
    n = np.cross(cam[tri[:, 1]] - cam[tri[:, 0]], cam[tri[:, 2]] - cam[tri[:, 0]])
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    facing = n[:, 2] < 0  # camera looks down +z_cam
    depth = cam[tri, 2].mean(axis=1)
    img = Image.new("RGB", (size, size), (30, 30, 36))
    ids = Image.new("I", (size, size), -1)
    draw, draw_ids = ImageDraw.Draw(img), ImageDraw.Draw(ids)
    for t in np.nonzero(facing)[0][np.argsort(-depth[facing])]:
        shade = int(60 + 170 * abs(n[t, 2]))
        corners = [tuple(p) for p in xy[tri[t]]]
        draw.polygon(corners, fill=(shade, shade, int(shade * 0.95)))
        draw_ids.polygon(corners, fill=int(t))
    # A vertex is visible unless the surface drawn at its pixel lies clearly in front of it.
    top = np.asarray(ids, dtype=np.int64)
    px = np.clip(np.round(xy).astype(np.int64), 0, size - 1)
    front = top[px[:, 1], px[:, 0]]
    nearest = np.where(front >= 0, depth[np.maximum(front, 0)], np.inf)
    visible = cam[:, 2] <= nearest + 0.5
    return img, xy, visible


def render_polylines(
    template: Template,
    path: str | os.PathLike[str],
    *,
    polylines: Mapping[str, NDArray[np.int64]] | None = None,
    vertices: F64 | None = None,
    size: int = 640,
) -> None:
    """Write a PNG: front and side (azimuth +60°) views with every polyline drawn in colour."""
    v = template.vertices if vertices is None else vertices
    lines = template.polylines if polylines is None else polylines
    panels = []
    for az in (0.0, 60.0):
        img, xy, visible = _view(template, v, az, size)
        draw = ImageDraw.Draw(img)
        for k, (name, ids) in enumerate(lines.items()):
            colour = COLOURS[k % len(COLOURS)]
            for a, b in itertools.pairwise(ids):
                if visible[a] and visible[b]:  # segments facing away stay hidden
                    draw.line([tuple(xy[a]), tuple(xy[b])], fill=colour, width=3)
            if az == 0.0:
                draw.text((8, 8 + 14 * k), name, fill=colour)
        panels.append(img)
    out = Image.new("RGB", (2 * size, size))
    for k, panel in enumerate(panels):
        out.paste(panel, (k * size, 0))
    buf = io.BytesIO()
    out.save(buf, format="PNG")
    atomic_write_bytes(path, buf.getvalue())
