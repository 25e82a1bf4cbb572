"""A Wavefront OBJ reader that keeps vertex order, polygons and per-corner UV indices.

General mesh libraries (trimesh, ...) split vertices along UV seams or reorder them on load;
facesynth needs the template's exact vertex numbering (every mesh it writes is compared vertex by
vertex), quads for export, and per-corner UVs, so this small reader returns exactly what the file
says.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from facesynth.errors import TemplateError

__all__ = ["ObjMesh", "read_obj", "read_obj_vertices"]


@dataclass(frozen=True)
class ObjMesh:
    """The content of an OBJ file.

    Attributes:
        vertices: (V, 3) float64 positions.
        uvs: (U, 2) float64 texture coordinates (v up), possibly empty.
        faces: (F, N) int32 vertex ids per polygon, padded with -1 (N = largest polygon size).
        face_uvs: (F, N) int32 UV ids per polygon corner, -1 where absent.
        face_material: (F,) int32 index into ``materials`` (-1 before any ``usemtl``).
        materials: material names in order of first use.
    """

    vertices: NDArray[np.float64]
    uvs: NDArray[np.float64]
    faces: NDArray[np.int32]
    face_uvs: NDArray[np.int32]
    face_material: NDArray[np.int32]
    materials: tuple[str, ...]


def _lines_with(text: str, prefix: str) -> list[str]:
    n = len(prefix)
    return [line[n:] for line in text.splitlines() if line.startswith(prefix)]


def _floats(rows: list[str], width: int, path: Path, what: str) -> NDArray[np.float64]:
    if not rows:
        return np.zeros((0, width))
    try:
        values = np.array(" ".join(rows).split(), dtype=np.float64)
        return values.reshape(len(rows), -1)[:, :width].copy()
    except ValueError:
        # Rows with extra components (e.g. vertex colours) cannot be reshaped uniformly.
        try:
            return np.array([[float(x) for x in r.split()[:width]] for r in rows])
        except ValueError as exc:
            raise TemplateError(f"{path}: malformed {what} line ({exc})") from None


def read_obj_vertices(path: str | Path) -> NDArray[np.float64]:
    """Only the (V, 3) vertex positions of an OBJ file (fast path for shape files)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise TemplateError(f"{p}: cannot read ({exc.strerror})") from None
    return _floats(_lines_with(text, "v "), 3, p, "vertex")


def read_obj(path: str | Path) -> ObjMesh:
    """Parse an OBJ file's vertices, texture coordinates, polygons and materials.

    Negative (relative) indices are resolved; normals are ignored (facesynth recomputes them).
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise TemplateError(f"{p}: cannot read ({exc.strerror})") from None
    vertices = _floats(_lines_with(text, "v "), 3, p, "vertex")
    uvs = _floats(_lines_with(text, "vt "), 2, p, "texture coordinate")
    n_v, n_vt = len(vertices), len(uvs)

    faces: list[list[int]] = []
    face_uvs: list[list[int]] = []
    face_material: list[int] = []
    materials: list[str] = []
    current = -1
    for line in text.splitlines():
        if line.startswith("f "):
            vs: list[int] = []
            ts: list[int] = []
            for token in line[2:].split():
                parts = token.split("/")
                try:
                    vi = int(parts[0])
                    ti = int(parts[1]) if len(parts) > 1 and parts[1] else 0
                except ValueError:
                    raise TemplateError(f"{p}: malformed face line {line!r}") from None
                vs.append(vi - 1 if vi > 0 else n_v + vi)
                ts.append(ti - 1 if ti > 0 else (n_vt + ti if ti < 0 else -1))
            if len(vs) < 3:
                raise TemplateError(f"{p}: face with fewer than 3 corners: {line!r}")
            faces.append(vs)
            face_uvs.append(ts)
            face_material.append(current)
        elif line.startswith("usemtl "):
            name = line[7:].strip()
            if name not in materials:
                materials.append(name)
            current = materials.index(name)

    width = max((len(f) for f in faces), default=3)
    f_arr = np.full((len(faces), width), -1, dtype=np.int32)
    t_arr = np.full((len(faces), width), -1, dtype=np.int32)
    for i, (fv, ft) in enumerate(zip(faces, face_uvs, strict=True)):
        f_arr[i, : len(fv)] = fv
        t_arr[i, : len(ft)] = ft
    used = f_arr[f_arr >= 0]
    if used.size and (used.max() >= n_v or used.min() < 0):
        raise TemplateError(f"{p}: a face refers to a vertex that does not exist")
    return ObjMesh(
        vertices=vertices,
        uvs=uvs,
        faces=f_arr,
        face_uvs=t_arr,
        face_material=np.asarray(face_material, dtype=np.int32),
        materials=tuple(materials),
    )


def triangulate(
    faces: NDArray[np.int32],
) -> tuple[NDArray[np.int32], NDArray[np.int32], NDArray[np.int32]]:
    """Fan-triangulate padded polygons.

    Args:
        faces: (F, N) int32 polygon corner ids padded with -1.
    Returns:
        triangles: (T, 3) int32 corner ids; source_face: (T,) int32 polygon of each triangle;
        corners: (T, 3) int32 corner positions (0..N-1) within the source polygon, so per-corner
        attributes (UV ids) can be triangulated the same way.
    """
    sizes = np.sum(faces >= 0, axis=1)
    tris: list[NDArray[np.int32]] = []
    src: list[NDArray[np.int32]] = []
    corners: list[NDArray[np.int32]] = []
    for k in range(2, faces.shape[1]):
        sel = np.nonzero(sizes > k)[0].astype(np.int32)
        c = np.array([0, k - 1, k], dtype=np.int32)
        tris.append(faces[sel][:, c])
        src.append(sel)
        corners.append(np.broadcast_to(c, (len(sel), 3)))
    order_src = np.concatenate(src)
    # Keep triangles of one polygon adjacent and polygons in file order.
    order = np.argsort(order_src, kind="stable")
    return (
        np.concatenate(tris)[order].astype(np.int32),
        order_src[order].astype(np.int32),
        np.concatenate(corners)[order].astype(np.int32),
    )
