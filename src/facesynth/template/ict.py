"""Loading the ICT-FaceKit template (``assets/ict-facekit/FaceXModel/``) and its shapes.

Parsing the 2.5 MB neutral OBJ takes a quarter of a second; the parsed arrays are cached on disk
(:mod:`facesynth.template.cache`) and the loaded template in memory, so repeated loads cost a few
milliseconds.
"""

from __future__ import annotations

import functools
import json
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from facesynth.errors import InputError, TemplateError
from facesynth.meshio import read_obj, read_obj_vertices, triangulate
from facesynth.paths import ict_facekit_dir
from facesynth.template.cache import cached_arrays
from facesynth.template.model import LandmarkSet, Template

__all__ = ["ict_shape_names", "load_ict_shape", "load_template", "template_data", "template_regions"]

NEUTRAL = "generic_neutral_mesh.obj"


@functools.cache
def template_data() -> dict[str, Any]:
    """The template data shipped with facesynth (parts, landmark sets), ``data/ict_facekit.json``."""
    text = resources.files("facesynth.template").joinpath("data/ict_facekit.json").read_text()
    return json.loads(text)  # type: ignore[no-any-return]


@functools.cache
def template_regions() -> Mapping[str, tuple[int, int]]:
    """The template's named vertex ranges [start, stop), from the template data: every part
    (``face``, ``eyeballs``, ...) and ``narrow_face``. Read without the mesh files, for code
    that works on template-topology meshes without a loaded :class:`Template`."""
    data = template_data()
    ranges = {k: (int(a), int(b)) for k, (a, b) in data["parts"].items()}
    start, stop = data["narrow_face"]
    ranges["narrow_face"] = (int(start), int(stop))
    return MappingProxyType(ranges)


def _parse_neutral(path: Path) -> dict[str, NDArray[np.generic]]:
    mesh = read_obj(path)
    faces = mesh.faces
    if faces.shape[1] < 4:
        faces = np.pad(faces, ((0, 0), (0, 4 - faces.shape[1])), constant_values=-1)
        face_uvs = np.pad(mesh.face_uvs, ((0, 0), (0, 4 - mesh.face_uvs.shape[1])), constant_values=-1)
    else:
        face_uvs = mesh.face_uvs
    triangles, tri_face, corners = triangulate(faces)
    tri_uvs = np.take_along_axis(face_uvs[tri_face], corners, axis=1)
    return {
        "vertices": mesh.vertices,
        "uvs": mesh.uvs,
        "faces": faces,
        "face_uvs": face_uvs,
        "face_material": mesh.face_material,
        "materials": np.array(mesh.materials, dtype=np.str_),
        "triangles": triangles,
        "triangle_uvs": tri_uvs.astype(np.int32),
        "triangle_face": tri_face,
    }


def load_template(root: Path | None = None) -> Template:
    """The ICT-FaceKit generic head, with parts and landmark sets.

    Args:
        root: a data root holding ``assets/ict-facekit/`` (default :func:`facesynth.paths.data_root`).

    Landmark sets: ``"ibug68"`` (68 vertices, iBUG order), ``"pose13"`` (the paper's kind of 13
    pose points), ``"dense112"`` (the 68 plus 44 farthest-point samples of the narrow face area).
    """
    folder = ict_facekit_dir(root)
    return _load(folder.resolve())


@functools.cache
def _load(folder: Path) -> Template:
    path = folder / NEUTRAL
    arrays = cached_arrays(path, "template", lambda: _parse_neutral(path))
    try:
        indices = json.loads((folder / "vertex_indices.json").read_text())
        landmarks68 = np.asarray(indices["idx_to_landmark_verts"], dtype=np.int64)
    except (OSError, KeyError, ValueError) as exc:
        raise TemplateError(f"{folder / 'vertex_indices.json'}: cannot read landmarks ({exc})") from None
    if landmarks68.shape != (68,):
        raise TemplateError(f"{folder}: expected 68 landmark vertices, found {landmarks68.shape}")
    data = template_data()
    pose13 = data["landmark_sets"]["pose13"]
    extra = np.asarray(data["landmark_sets"]["dense112_extra"], dtype=np.int64)
    ibug_labels = tuple(f"ibug_{i}" for i in range(68))
    sets = {
        "ibug68": LandmarkSet("ibug68", ibug_labels, landmarks68),
        "pose13": LandmarkSet(
            "pose13",
            tuple(pose13),
            np.array([entry["vertex"] for entry in pose13.values()], dtype=np.int64),
        ),
        "dense112": LandmarkSet(
            "dense112",
            ibug_labels + tuple(f"extra_{i}" for i in range(len(extra))),
            np.concatenate([landmarks68, extra]),
        ),
    }
    arrays = dict(arrays.items())
    for value in arrays.values():
        value.setflags(write=False)
    return Template(
        vertices=arrays["vertices"].astype(np.float64),
        faces=arrays["faces"],  # type: ignore[arg-type]
        face_uvs=arrays["face_uvs"],  # type: ignore[arg-type]
        uvs=arrays["uvs"],  # type: ignore[arg-type]
        triangles=arrays["triangles"],  # type: ignore[arg-type]
        triangle_uvs=arrays["triangle_uvs"],  # type: ignore[arg-type]
        triangle_face=arrays["triangle_face"],  # type: ignore[arg-type]
        face_material=arrays["face_material"],  # type: ignore[arg-type]
        materials=tuple(str(m) for m in arrays["materials"]),
        parts={k: (int(a), int(b)) for k, (a, b) in data["parts"].items()},
        landmarks68=landmarks68,
        landmark_sets=sets,
        rigid_groups={
            name: np.concatenate([np.arange(a, b) for a, b in ranges]).astype(np.int64)
            for name, ranges in data["rigid_groups"].items()
        },
        polylines={name: np.asarray(ids, dtype=np.int64) for name, ids in data["polylines"].items()},
        regions=template_regions(),
        source=path,
    )


def ict_shape_names(root: Path | None = None) -> dict[str, list[str]]:
    """Names of the available shapes: ``{"identity": [...], "expression": [...]}``."""
    folder = ict_facekit_dir(root)
    indices = json.loads((folder / "vertex_indices.json").read_text())
    identities = sorted(p.stem for p in folder.glob("identity*.obj"))
    return {"identity": identities, "expression": list(indices["expressions"])}


def load_ict_shape(name: str, root: Path | None = None) -> NDArray[np.float64]:
    """(V, 3) vertex positions of an ICT shape file (``identity003``, ``jawOpen``, ...), cached.

    A shape's *mode* is its positions minus the neutral's.
    """
    folder = ict_facekit_dir(root)
    path = folder / f"{name}.obj"
    if not path.is_file():
        names = ict_shape_names(root)
        raise InputError(
            f"shape {name!r} not found in {folder}; identities: {names['identity']}, "
            f"expressions: {len(names['expression'])} ARKit names such as {names['expression'][:3]}"
        )
    arrays = cached_arrays(path, "shape", lambda: {"vertices": read_obj_vertices(path)})
    return arrays["vertices"].astype(np.float64)
