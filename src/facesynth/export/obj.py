"""Writing meshes with the template's topology as Wavefront OBJ (quads and UVs kept)."""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from facesynth.errors import InputError
from facesynth.fileio import atomic_write_bytes
from facesynth.render.mesh import TexturedMesh
from facesynth.template import Template

__all__ = ["read_mtl_textures", "write_obj", "write_textured_obj"]


def write_obj(
    path: str | os.PathLike[str],
    template: Template,
    vertices: ArrayLike,
    *,
    comment: str = "",
    mtllib: str | None = None,
) -> None:
    """Write ``vertices`` with ``template``'s polygons, UVs and material groups, atomically.

    The vertex count and order are the template's, so any two written meshes compare vertex by
    vertex. Polygons are written as in the template (quads stay quads); materials are named with
    ``usemtl``, and ``mtllib`` names the material library beside it when given (the texture
    stage writes it).
    """
    v = np.asarray(vertices, dtype=np.float64)
    if v.shape != template.vertices.shape:
        raise InputError(f"vertices: expected shape {template.vertices.shape}, got {v.shape}")
    if not np.all(np.isfinite(v)):
        raise InputError("vertices: must be finite")
    out = io.StringIO()
    out.write("# written by facesynth\n")
    for line in comment.splitlines():
        out.write(f"# {line}\n")
    if mtllib is not None:
        out.write(f"mtllib {mtllib}\n")
    np.savetxt(out, v, fmt="v %.6f %.6f %.6f")
    np.savetxt(out, template.uvs, fmt="vt %.6f %.6f")
    faces = template.faces + 1
    uvs = template.face_uvs + 1
    current = -2
    for f in range(len(faces)):
        mat = int(template.face_material[f])
        if mat != current and mat >= 0:
            out.write(f"usemtl {template.materials[mat]}\n")
        current = mat
        n = int(np.sum(faces[f] > 0))
        corners = " ".join(
            f"{faces[f, k]}/{uvs[f, k]}" if uvs[f, k] > 0 else f"{faces[f, k]}" for k in range(n)
        )
        out.write(f"f {corners}\n")
    atomic_write_bytes(path, out.getvalue().encode("ascii"))


def write_textured_obj(
    path: str | os.PathLike[str], mesh: TexturedMesh, *, texture_file: str | None = None
) -> None:
    """Write any triangle mesh with per-corner UVs (e.g. cylindrical ones) as OBJ, atomically.

    With ``texture_file`` an MTL beside it names the texture, so Blender and three.js show it.
    """
    out = io.StringIO()
    out.write("# written by facesynth\n")
    target = Path(path)
    if texture_file is not None:
        mtl = target.with_suffix(".mtl")
        atomic_write_bytes(mtl, f"newmtl skin\nKd 1 1 1\nmap_Kd {texture_file}\n".encode())
        out.write(f"mtllib {mtl.name}\nusemtl skin\n")
    np.savetxt(out, mesh.vertices, fmt="v %.6f %.6f %.6f")
    np.savetxt(out, mesh.uvs, fmt="vt %.6f %.6f")
    f = mesh.triangles + 1
    t = mesh.triangle_uvs + 1
    rows = np.stack([f[:, 0], t[:, 0], f[:, 1], t[:, 1], f[:, 2], t[:, 2]], axis=1)
    np.savetxt(out, rows, fmt="f %d/%d %d/%d %d/%d")
    atomic_write_bytes(target, out.getvalue().encode("ascii"))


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
