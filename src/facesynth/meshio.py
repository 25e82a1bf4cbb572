"""Mesh files: Wavefront OBJ and MTL, read and written in one place.

General mesh libraries (trimesh, ...) split vertices along UV seams or reorder them on load;
facesynth needs the template's exact vertex numbering (every mesh it writes is compared vertex by
vertex), quads for export, and per-corner UVs, so this small reader returns exactly what the file
says, and the writers keep the polygons, UVs and material groups they are given.

Per-material textures have one naming scheme (:func:`texture_file_names`): the first (largest)
material's texture is ``STEM.png``, every other one ``STEM_MATERIAL.png``; an MTL beside the OBJ
names them (``map_Kd``), and materials without a texture are written fully transparent (``d 0``).
Every file is written atomically.
"""

from __future__ import annotations

import contextlib
import io
import os
import weakref
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

import numpy as np
from numpy.typing import ArrayLike, NDArray

from facesynth.checks import as_array
from facesynth.errors import TemplateError
from facesynth.fileio import atomic_write_bytes

__all__ = [
    "OBJ_UNIT_CM",
    "ObjMesh",
    "PolygonTopology",
    "material_library",
    "obj_unit_cm",
    "read_mtl_textures",
    "read_obj",
    "read_obj_vertices",
    "texture_file_names",
    "triangulate",
    "write_mtl",
    "write_obj",
    "write_triangle_obj",
]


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


# The unit comment facesynth writes into an OBJ (``# units: metres``) -> centimetres per unit.
OBJ_UNIT_CM = {"centimetres": 1.0, "metres": 100.0}


def obj_unit_cm(path: str | Path) -> float | None:
    """Centimetres per unit of an OBJ that says its unit in facesynth's comment (``# units:
    metres`` or ``centimetres``, among the comments before the first vertex); None when it does
    not say."""
    with open(path, encoding="utf-8", errors="replace") as f:
        for line in f:
            if not line.startswith("#"):
                if line.strip():
                    break
                continue
            key, sep, value = line[1:].partition(":")
            if sep and key.strip() == "units" and value.strip() in OBJ_UNIT_CM:
                return OBJ_UNIT_CM[value.strip()]
    return None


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


class PolygonTopology(Protocol):
    """Polygons with per-corner UVs and material groups (an :class:`ObjMesh`, the Template).

    Attributes:
        vertices: (V, 3) float64 positions (their count and order are the topology's).
        faces: (F, N) int32 vertex ids per polygon, padded with -1.
        face_uvs: (F, N) int32 UV ids per corner, -1 where absent.
        uvs: (U, 2) float64 texture coordinates (v up).
        face_material: (F,) int32 index into ``materials`` (-1: none).
        materials: material names.
    """

    @property
    def vertices(self) -> NDArray[np.float64]: ...
    @property
    def faces(self) -> NDArray[np.int32]: ...
    @property
    def face_uvs(self) -> NDArray[np.int32]: ...
    @property
    def uvs(self) -> NDArray[np.float64]: ...
    @property
    def face_material(self) -> NDArray[np.int32]: ...
    @property
    def materials(self) -> tuple[str, ...]: ...


# The UV and polygon lines of an OBJ depend on the topology alone: formatted once per
# topology (26,719 vertices' polygons take a second to format, the vertices a tenth of it).
_POLYGON_BLOCKS: weakref.WeakKeyDictionary[object, str] = weakref.WeakKeyDictionary()


def _polygon_block(topology: PolygonTopology) -> str:
    """The ``vt``, ``usemtl`` and ``f`` lines of ``topology`` (cached while it lives)."""
    try:
        return _POLYGON_BLOCKS[topology]
    except (KeyError, TypeError):
        pass
    out = io.StringIO()
    np.savetxt(out, topology.uvs, fmt="vt %.6f %.6f")
    faces = topology.faces + 1
    uvs = topology.face_uvs + 1
    current = -2
    for f in range(len(faces)):
        mat = int(topology.face_material[f])
        if mat != current and mat >= 0:
            out.write(f"usemtl {topology.materials[mat]}\n")
        current = mat
        n = int(np.sum(faces[f] > 0))
        corners = " ".join(
            f"{faces[f, k]}/{uvs[f, k]}" if uvs[f, k] > 0 else f"{faces[f, k]}" for k in range(n)
        )
        out.write(f"f {corners}\n")
    block = out.getvalue()
    with contextlib.suppress(TypeError):  # not weakly referable: formatted every time
        _POLYGON_BLOCKS[topology] = block
    return block


def write_obj(
    path: str | os.PathLike[str],
    topology: PolygonTopology,
    vertices: ArrayLike,
    *,
    comment: str = "",
    mtllib: str | None = None,
) -> None:
    """Write ``vertices`` with ``topology``'s polygons, UVs and material groups, atomically.

    Args:
        topology: the polygons (e.g. the Template); ``vertices`` must have its vertex count.
        vertices: (V, 3) float positions, finite.
        comment: lines written as ``#`` comments after the header.
        mtllib: the material library beside the OBJ to name (``mtllib``), if any.

    The vertex count and order are the topology's, so any two written meshes compare vertex by
    vertex. Polygons are written as given (quads stay quads); materials are named with ``usemtl``.
    """
    v = as_array(vertices, "vertices", topology.vertices.shape, finite=True)
    out = io.StringIO()
    out.write("# written by facesynth\n")
    for line in comment.splitlines():
        out.write(f"# {line}\n")
    if mtllib is not None:
        out.write(f"mtllib {mtllib}\n")
    np.savetxt(out, v, fmt="v %.6f %.6f %.6f")
    out.write(_polygon_block(topology))
    atomic_write_bytes(path, out.getvalue().encode("ascii"))


def write_triangle_obj(
    path: str | os.PathLike[str],
    vertices: ArrayLike,
    uvs: ArrayLike,
    triangles: ArrayLike,
    triangle_uvs: ArrayLike,
    *,
    texture_file: str | None = None,
) -> None:
    """Write a triangle mesh with per-corner UVs (e.g. cylindrical ones) as OBJ, atomically.

    Args:
        vertices: (V, 3) float positions. uvs: (U, 2) float texture coordinates (v up).
        triangles: (T, 3) int vertex ids. triangle_uvs: (T, 3) int UV ids per corner.
        texture_file: with it, an MTL beside the OBJ (same stem) names the texture as material
            ``skin``, so Blender and three.js show it.
    """
    out = io.StringIO()
    out.write("# written by facesynth\n")
    target = Path(path)
    if texture_file is not None:
        mtl = target.with_suffix(".mtl")
        write_mtl(mtl, {"skin": texture_file})
        out.write(f"mtllib {mtl.name}\nusemtl skin\n")
    np.savetxt(out, np.asarray(vertices, dtype=np.float64), fmt="v %.6f %.6f %.6f")
    np.savetxt(out, np.asarray(uvs, dtype=np.float64), fmt="vt %.6f %.6f")
    f = np.asarray(triangles) + 1
    t = np.asarray(triangle_uvs) + 1
    rows = np.stack([f[:, 0], t[:, 0], f[:, 1], t[:, 1], f[:, 2], t[:, 2]], axis=1)
    np.savetxt(out, rows, fmt="f %d/%d %d/%d %d/%d")
    atomic_write_bytes(target, out.getvalue().encode("ascii"))


def texture_file_names(stem: str, materials: Sequence[str]) -> dict[str, str]:
    """material -> texture file name: the first (largest) material ``STEM.png``, each other
    ``STEM_MATERIAL.png`` (a single unnamed material ``""`` gets ``STEM.png``)."""
    return {name: f"{stem}.png" if k == 0 else f"{stem}_{name}.png" for k, name in enumerate(materials)}


def material_library(
    stem: str, textured: Sequence[str], materials: Sequence[str] = ()
) -> dict[str, str | None]:
    """What an MTL beside a textured mesh lists (for :func:`write_mtl`): the ``textured``
    materials (largest first) with their texture files (:func:`texture_file_names`), then every
    other of ``materials`` with no texture (written transparent)."""
    entries: dict[str, str | None] = dict(texture_file_names(stem, textured))
    entries.update({m: None for m in materials if m not in entries})
    return entries


def write_mtl(path: str | os.PathLike[str], textures: Mapping[str, str | None]) -> None:
    """Write a material library, atomically: per material, in order, its texture (``map_Kd``,
    a file name relative to the MTL) or, for ``None``, a fully transparent material (``d 0``:
    ICT's overlay shells, eye occlusion and tear film, which have no texture of their own)."""
    lines = [
        f"newmtl {name}\nKd 1 1 1\n" + (f"map_Kd {file}\n" if file is not None else "d 0\n")
        for name, file in textures.items()
    ]
    atomic_write_bytes(path, "\n".join(lines).encode())


def read_mtl_textures(path: str | os.PathLike[str]) -> dict[str, str]:
    """material -> texture file (``map_Kd``, as written, relative to the MTL) of an MTL file, in
    the file's order; materials without a texture are left out."""
    out: dict[str, str] = {}
    material = ""
    for line in Path(path).read_text(encoding="utf-8").splitlines():
        if line.startswith("newmtl "):
            material = line.split(None, 1)[1].strip()
        elif line.startswith("map_Kd "):
            out[material] = line.split(None, 1)[1].strip()
    return out
