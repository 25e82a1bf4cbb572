"""What the browser draws, computed by the library: the subject and template as GPU-ready
geometry, and the fitted mesh of an expression projected into its photographs as a wireframe.

Arrays travel as base64 of little-endian float32 / uint32 (a JSON document the browser turns
into typed arrays without parsing numbers). Results are cached per file modification time, so a
rebuilt expression or subject is picked up on the next request.
"""

from __future__ import annotations

import base64
import threading
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from facesynth.errors import NotFoundError, ProjectError
from facesynth.project.layout import ExpressionFolder, ProjectFiles

__all__ = ["SceneCache", "b64"]

# Triangles kept in the real-time view's lighter levels of detail, used while frames are slow:
# software WebGL pays about 1.3 us per triangle whatever the resolution (51k -> 7.6k -> 3k).
LOD_KEEP = 0.15
LOD2_KEEP = 0.06


def b64(a: NDArray[Any], dtype: type = np.float32) -> str:
    """Base64 of ``a`` as contiguous little-endian ``dtype`` (float32 or uint32)."""
    return base64.b64encode(
        np.ascontiguousarray(a, dtype=np.dtype(dtype).newbyteorder("<")).tobytes()
    ).decode()


def _stamp(paths: list[Path]) -> tuple[float, ...]:
    return tuple(p.stat().st_mtime_ns if p.is_file() else -1 for p in paths)


class SceneCache:
    """Geometry payloads of one project, recomputed when their source files change."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self._lock = threading.Lock()
        self._cache: dict[str, tuple[tuple[float, ...], Any]] = {}
        self._building: dict[str, threading.RLock] = {}

    def _cached(self, key: str, paths: list[Path], build: Any) -> Any:
        """The value of ``key`` for the current ``paths``, built once however many requests ask
        at the same time (the others wait for it; 200 concurrent cold requests used to build it
        as many times, 10 GB, and cache whichever finished last)."""
        with self._lock:
            key_lock = self._building.setdefault(key, threading.RLock())
        with key_lock:
            stamp = _stamp(paths)
            with self._lock:
                hit = self._cache.get(key)
                if hit is not None and hit[0] == stamp:
                    return hit[1]
            value = build()
            with self._lock:
                self._cache[key] = (stamp, value)
            return value

    @property
    def template(self) -> Any:
        from facesynth.template import load_template

        return load_template()

    def template_geometry(self) -> dict[str, Any]:
        """The template for picking vertices: positions, triangles, landmark sets, polylines."""

        def build() -> dict[str, Any]:
            from facesynth.render import TexturedMesh

            t = self.template
            mesh = TexturedMesh.from_template(t)
            return {
                "n_vertices": t.n_vertices,
                "positions": b64(t.vertices),
                "index": b64(mesh.triangles, np.uint32),
                "landmarks": {
                    name: {"labels": list(s.labels), "vertices": s.vertices.tolist()}
                    for name, s in t.landmark_sets.items()
                },
                "polylines": {name: ids.tolist() for name, ids in t.polylines.items()},
                "face_vertices": t.regions["face"][1],
            }

        return self._cached("template", [], build)  # type: ignore[no-any-return]

    def subject(self) -> Any:
        from facesynth.expression.io import SUBJECT_FILE, load_subject

        path = ProjectFiles(self.root).subject / SUBJECT_FILE
        if not path.is_file():
            raise ProjectError("the project has no subject yet (build its neutral first)")
        return self._cached("subject", [path], lambda: load_subject(path.parent))

    def rig(self) -> Any:
        """The project's rig (:class:`facesynth.rig.PersonalRig`), or None before ``facesynth
        rig`` or when it was made from an earlier build of the neutral (stale)."""
        from facesynth.errors import StaleRigError
        from facesynth.expression.io import SUBJECT_FILE
        from facesynth.rig.io import RIG_FILE, load_current_rig

        files = ProjectFiles(self.root)
        path = files.rig / RIG_FILE
        if not path.is_file():
            return None
        subject = self.subject()

        def build() -> Any:
            try:
                return load_current_rig(files.rig, subject.expressions[subject.neutral].vertices)
            except StaleRigError:
                return None

        return self._cached("rig", [path, files.subject / SUBJECT_FILE], build)

    def subject_files(self) -> set[str]:
        """File names the subject's textures use (the only ones served from its folder)."""
        from facesynth.expression.io import SUBJECT_FILE, subject_texture_files

        path = ProjectFiles(self.root).subject / SUBJECT_FILE

        def build() -> set[str]:
            return {f for files in subject_texture_files(path.parent).values() for f in files.values()}

        return self._cached("subject_files", [path], build)  # type: ignore[no-any-return]

    def subject_geometry(self) -> dict[str, Any]:
        """The subject for real-time blending: seam-split topology and UVs, every expression's
        positions, each material's texture file per expression, and the six regions."""
        from facesynth.expression.io import SUBJECT_FILE, subject_texture_files

        path = ProjectFiles(self.root).subject / SUBJECT_FILE
        subject = self.subject()

        def build() -> dict[str, Any]:
            from facesynth.expression.regions import REGIONS, region_memberships
            from facesynth.render import TexturedMesh
            from facesynth.render.lod import coarser_triangles

            t = self.template
            if subject.n_vertices != t.n_vertices:
                raise ProjectError("the subject's meshes are not in the template's topology")
            split = TexturedMesh.from_template(t).split_corners()
            pts = t.vertices[split.vertex]
            listed = subject_texture_files(path.parent)
            files: dict[str, dict[str, str | None]] = {}
            for name in subject.names:
                textures = listed[name]
                only = next(iter(textures.values())) if len(textures) == 1 else None
                files[name] = {m: textures.get(m, only) for m, _ in split.groups}
            return {
                "name": subject.name,
                "names": list(subject.names),
                "neutral": subject.neutral,
                "n_vertices": subject.n_vertices,
                "split_vertex": b64(split.vertex, np.uint32),
                "uv": b64(split.uv),
                "groups": [
                    {
                        "material": m,
                        "index": b64(split.triangles[tris], np.uint32),
                        "lod": b64(coarser_triangles(pts, split.triangles[tris], LOD_KEEP), np.uint32),
                        "lod2": b64(coarser_triangles(pts, split.triangles[tris], LOD2_KEEP), np.uint32),
                    }
                    for m, tris in split.groups
                ],
                "positions": {n: b64(subject.expressions[n].vertices) for n in subject.names},
                "textures": files,
                "regions": {"names": list(REGIONS), "memberships": b64(region_memberships(t))},
                "eyes": {
                    g: t.rigid_groups[g].tolist() for g in ("eye_left", "eye_right") if g in t.rigid_groups
                },
                "face_vertices": t.regions["face"][1],
            }

        return self._cached("subject_geometry", [path], build)  # type: ignore[no-any-return]

    def overlay(self, folder: ExpressionFolder, view: str) -> dict[str, Any]:
        """The expression's fitted face (its ``mesh.obj``) seen by camera ``view`` of its
        ``cameras.json``: the edges of its front-facing triangles as (S, 4) pixel segments
        ``x0, y0, x1, y1``."""
        mesh_path, cams_path = folder.mesh, folder.cameras
        name = folder.root.name
        if not folder.is_posed():
            raise ProjectError(f"{name!r} has no fitted mesh and cameras yet (run pose and fit)")

        def build() -> dict[str, Any]:
            cams = folder.load_cameras()
            if view not in cams.cameras:
                raise NotFoundError(f"view {view!r} is not in the project's cameras of {name!r}")
            cam = cams.cameras[view]
            vertices = folder.read_vertices()
            tris = self.template.triangles
            # The face part, where a misfit shows.
            tris = tris[np.all(tris < self.template.regions["face"][1], axis=1)]
            a, b, c = (vertices[tris[:, i]] for i in range(3))
            normal = np.cross(b - a, c - a)
            facing = np.einsum("ij,ij->i", normal, cam.centre[None, :] - a) > 0
            tris = tris[facing]
            edges = np.sort(np.concatenate([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]]), axis=1)
            edges = np.unique(edges, axis=0)
            px = cam.project(vertices)
            segments = np.concatenate([px[edges[:, 0]], px[edges[:, 1]]], axis=1)
            return {"view": view, "width": cam.width, "height": cam.height, "segments": b64(segments)}

        return self._cached(f"overlay:{name}:{view}", [mesh_path, cams_path], build)  # type: ignore[no-any-return]
