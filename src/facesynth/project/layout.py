"""Where a project keeps its files: the only module that spells a project file's name.

Layout::

    PROJECT/project.json                  the project document (facesynth/project@1)
    PROJECT/photos/EXPR/STEM.jpg          the photographs, copied in by ``facesynth add``
    PROJECT/calibration.json              optional known intrinsics and distortion
    PROJECT/build.log                     every build's log lines, appended
    PROJECT/expressions/EXPR/             one folder per expression (:class:`ExpressionFolder`)
    PROJECT/subject/                      the Subject of all of them (facesynth/subject@1)
    PROJECT/rig/                          the person's rig (facesynth/rig@1), by ``facesynth rig``
    PROJECT/design.json, design_paint.npz the studio's design view (sliders, painted weights)
    PROJECT/timeline.json                 the studio's timeline
    PROJECT/exports/                      the studio's exports (GLB, MP4)

An expression folder holds, in DESIGN.md's formats: ``annotations.json``, ``cameras.json``,
``mesh.obj`` + ``mesh.mtl``, the textures the MTL names (:func:`facesynth.meshio.texture_file_names`
with the stem ``texture``: ``texture.png`` for the skin, ``texture_MATERIAL.png`` for the others),
``build.json`` (the build state), ``landmarks.json`` (raw detections) or ``transfer.json`` (marks
carried over from another expression, §5), ``masks/VIEW.png`` (person masks, the build's or the
user's), ``placed.json`` (photographs without a readable face, placed by feature matches),
``undistorted/VIEW.png`` with a calibration, and the studio's caches ``thumbnail_SIZE.*`` and
``view_textures_SIZE.*``.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from facesynth.annotations import Annotations, load_annotations
from facesynth.camera import Camera
from facesynth.camera_file import CameraSet, load_cameras, save_cameras
from facesynth.errors import ProjectError
from facesynth.fileio import atomic_write_bytes, atomic_write_json, json_bytes
from facesynth.images import Photo, load_image, save_image
from facesynth.meshio import (
    PolygonTopology,
    material_library,
    read_mtl_textures,
    read_obj_vertices,
    write_mtl,
    write_obj,
)
from facesynth.project.state import BuildState, file_digest

__all__ = [
    "EXPORT_FILES",
    "PROJECT_FILE",
    "TEXTURE_STEM",
    "ExpressionFolder",
    "ProjectFiles",
]

PROJECT_FILE = "project.json"
CALIBRATION_FILE = "calibration.json"
TEXTURE_STEM = "texture"

ANNOTATIONS = "annotations.json"
CAMERAS = "cameras.json"
MESH = "mesh.obj"
MTL = "mesh.mtl"
BUILD_STATE = "build.json"
LANDMARKS = "landmarks.json"
TRANSFER = "transfer.json"
PLACED = "placed.json"
PLACED_FORMAT = "facesynth/placed@1"
MASKS_DIR = "masks"
MASKS_WRITTEN = "build.json"
MASKS_FORMAT = "facesynth/masks-written@1"
LANDMARKS_FORMAT = "facesynth/landmarks@1"
TRANSFER_FORMAT = "facesynth/transfer@1"

SUBJECT_DIR = "subject"
RIG_DIR = "rig"
BUILD_LOG = "build.log"
DESIGN_FILE = "design.json"
PAINT_FILE = "design_paint.npz"
TIMELINE_FILE = "timeline.json"
EXPORTS_DIR = "exports"
# What the studio exports, by kind, into EXPORTS_DIR.
EXPORT_FILES = {"video": "animation.mp4", "glb": "subject.glb"}


def _read_report(path: Path) -> Any:
    """A JSON file the build wrote; a damaged one is a :class:`ProjectError` naming it."""
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ProjectError(f"{path}: unreadable ({exc}); build again to rewrite it") from exc


@dataclass(frozen=True)
class ExpressionFolder:
    """``PROJECT/expressions/NAME/``: the paths of its files, and reading and writing them.

    Attributes:
        root: the folder (it need not exist yet).
    """

    root: Path

    # --- paths ------------------------------------------------------------------------------
    @property
    def annotations(self) -> Path:
        return self.root / ANNOTATIONS

    @property
    def cameras(self) -> Path:
        return self.root / CAMERAS

    @property
    def mesh(self) -> Path:
        return self.root / MESH

    @property
    def mtl(self) -> Path:
        return self.root / MTL

    @property
    def build_state_file(self) -> Path:
        return self.root / BUILD_STATE

    @property
    def landmarks(self) -> Path:
        return self.root / LANDMARKS

    @property
    def transfer(self) -> Path:
        return self.root / TRANSFER

    @property
    def placed(self) -> Path:
        return self.root / PLACED

    def save_placed(
        self, cameras: Mapping[str, Camera], left_out: Mapping[str, str], report: Mapping[str, Any]
    ) -> None:
        """``placed.json``: the photographs without a readable face that the fit placed by
        feature matches (view -> camera), those it could not (view -> why), and per view what
        the placement measured."""
        doc = {
            "format": PLACED_FORMAT,
            "cameras": {v: c.to_json() for v, c in cameras.items()},
            "left_out": dict(left_out),
            "report": dict(report),
        }
        atomic_write_json(self.placed, doc)

    def load_placed(self) -> tuple[dict[str, Camera], dict[str, str]]:
        """The placed photographs' cameras and the reasons of those left out (both empty when
        ``placed.json`` is missing)."""
        if not self.placed.is_file():
            return {}, {}
        doc = _read_report(self.placed)
        if (
            not isinstance(doc, dict)
            or doc.get("format") != PLACED_FORMAT
            or not isinstance(doc.get("cameras", {}), dict)
            or not isinstance(doc.get("left_out", {}), dict)
        ):
            raise ProjectError(f"{self.placed}: not a {PLACED_FORMAT} file")
        cams = {v: Camera.from_json(c, f"{self.placed}: {v}") for v, c in doc.get("cameras", {}).items()}
        return cams, {str(v): str(w) for v, w in doc.get("left_out", {}).items()}

    def placed_report(self) -> dict[str, Any]:
        """What the placement measured per view (``placed.json``'s report; empty when missing)."""
        if not self.placed.is_file():
            return {}
        self.load_placed()  # checks the format
        report = _read_report(self.placed).get("report", {})
        return dict(report) if isinstance(report, dict) else {}

    def placed_photos(self, originals: Mapping[str, Path]) -> list[Photo]:
        """The photographs the fit placed (``placed.json``) with their images: the undistorted
        one where the build wrote it, else ``originals[view]``. Views not in ``originals``, or
        marked since (in the annotations), are skipped."""
        cameras, _ = self.load_placed()
        marked = set(self.load_annotations().images) if self.annotations.is_file() else set()
        out = []
        for view, cam in cameras.items():
            if view in originals and view not in marked:
                path = self.undistorted(view)
                image = load_image(path if path.is_file() else originals[view])
                out.append(Photo(name=view, camera=cam, image=image))
        return out

    def detected_jawlines(self) -> dict[str, NDArray[np.float64]]:
        """view -> (17, 2) the detected jawline (iBUG 0-16) of each view in ``landmarks.json``
        (empty when the marks were not detected: the user's own, or transferred)."""
        if not self.landmarks.is_file() or not self.annotations.is_file():
            return {}
        doc = _read_report(self.landmarks)
        views = doc.get("views") if isinstance(doc, dict) else None
        out: dict[str, NDArray[np.float64]] = {}
        for view, entry in (views or {}).items():
            pts = entry.get("points") if isinstance(entry, dict) else None
            if isinstance(pts, list) and len(pts) == 68:
                out[str(view)] = np.asarray(pts, dtype=np.float64)[0:17]
        return out

    def faceless(self) -> dict[str, str]:
        """The photographs the landmark stage left out (view -> why), from ``landmarks.json``."""
        if not self.landmarks.is_file():
            return {}
        doc = _read_report(self.landmarks)
        left = doc.get("left_out") if isinstance(doc, dict) else None
        return {str(v): str(w) for v, w in left.items()} if isinstance(left, dict) else {}

    def undistorted(self, view: str) -> Path:
        """The undistorted photograph of ``view`` (written with a calibration)."""
        return self.root / self.undistorted_reference(view)

    @staticmethod
    def undistorted_reference(view: str) -> Path:
        """``undistorted/VIEW.png``, relative to the folder (as the annotations refer to it)."""
        return Path("undistorted") / f"{view}.png"

    @staticmethod
    def photo_reference(photo_path: str | os.PathLike[str]) -> Path:
        """A project photograph's path (relative to the project) as seen from the folder."""
        return Path("..") / ".." / Path(photo_path)

    @staticmethod
    def mask_reference(view: str) -> str:
        """``masks/VIEW.png``, relative to the folder (the person mask of ``view``)."""
        return f"{MASKS_DIR}/{view}.png"

    def mask(self, view: str) -> Path:
        """The person mask of ``view`` (white: the person), the build's or the user's own."""
        return self.root / self.mask_reference(view)

    def load_mask(self, view: str, width: int, height: int) -> NDArray[np.bool_]:
        """(height, width) bool person mask of ``view`` from its file (any image: above half
        grey is the person); raises ProjectError naming the file when its size differs."""
        path = self.mask(view)
        grey = load_image(path).mean(axis=2)
        if grey.shape != (height, width):
            raise ProjectError(
                f"{path}: the mask is {grey.shape[1]}x{grey.shape[0]}, its photograph {width}x{height}"
            )
        mask: NDArray[np.bool_] = grey > 0.5
        return mask

    def save_mask(self, view: str, mask: NDArray[np.bool_]) -> None:
        """Write ``view``'s person mask (8-bit PNG, white on the person) as the build's own.
        The digest of what the build wrote is kept beside the masks
        (``masks/build.json``), so a mask is told from the user's even when the stage that
        wrote it failed later and its build state was forgotten."""
        save_image(self.mask(view), mask.astype(np.float64))
        written = self._masks_written()
        written[view] = file_digest(self.mask(view))
        atomic_write_json(self.root / MASKS_DIR / MASKS_WRITTEN, {"format": MASKS_FORMAT, "written": written})

    def _masks_written(self) -> dict[str, Any]:
        path = self.root / MASKS_DIR / MASKS_WRITTEN
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
            written = doc.get("written") if doc.get("format") == MASKS_FORMAT else None
            return dict(written) if isinstance(written, dict) else {}
        except (OSError, ValueError, AttributeError):
            return {}  # none yet, or damaged: every mask there counts as the user's

    def with_masks(self, photos: list[Photo]) -> list[Photo]:
        """``photos`` with the person masks the folder holds (the build's or the user's), as the
        texture stage used them; a photograph without a mask file stays unmasked."""
        return [
            replace(p, mask=self.load_mask(p.name, p.camera.width, p.camera.height))
            if self.mask(p.name).is_file()
            else p
            for p in photos
        ]

    def mask_files(self, views: list[str]) -> list[Path]:
        """The mask files of ``views`` that exist."""
        return [self.mask(v) for v in views if self.mask(v).is_file()]

    def _mask_owners(self, views: list[str]) -> dict[str, bool]:
        """view -> whether its mask file is the build's own (True) or the user's (False), for
        the views that have one."""
        written = self._masks_written()
        return {v: d == written.get(v) for v in views if (d := file_digest(self.mask(v))) is not None}

    def user_masks(self, views: list[str]) -> list[Path]:
        """The masks of ``views`` the build did not write (the user's own): used as given."""
        return [self.mask(v) for v, own in self._mask_owners(views).items() if not own]

    def build_masks(self, views: list[str]) -> list[str]:
        """The masks of ``views`` the build wrote, relative to the folder (texture-stage outputs)."""
        return [self.mask_reference(v) for v, own in self._mask_owners(views).items() if own]

    def thumbnail(self, size: int) -> tuple[Path, Path]:
        """(image, digest stamp) of the studio's thumbnail at ``size`` pixels."""
        return self.root / f"thumbnail_{size}.png", self.root / f"thumbnail_{size}.json"

    def view_textures(self, size: int) -> tuple[Path, Path]:
        """(image, description) of the studio's view-dependent face textures at ``size``."""
        return self.root / f"view_textures_{size}.png", self.root / f"view_textures_{size}.json"

    # --- what the stages read and write -----------------------------------------------------
    def state(self) -> BuildState:
        """The build state (``build.json``)."""
        return BuildState(self.build_state_file)

    def load_annotations(self) -> Annotations:
        return load_annotations(self.annotations)

    def save_annotations(self, annotations: Annotations) -> None:
        """Write the build's annotations, noted in ``build.json`` first: a kill or a failed
        stage after the write never makes them look like the user's."""
        data = json_bytes(annotations.to_json())
        self.state().note_generated(self.annotations.name, hashlib.sha256(data).hexdigest())
        atomic_write_bytes(self.annotations, data)

    def load_cameras(self) -> CameraSet:
        return load_cameras(self.cameras)

    def save_cameras(self, cameras: CameraSet) -> None:
        save_cameras(self.cameras, cameras)

    def is_posed(self) -> bool:
        """Whether the mesh and the cameras are there (built up to the fit)."""
        return self.mesh.is_file() and self.cameras.is_file()

    def read_vertices(self) -> NDArray[np.float64]:
        """(V, 3) float64 the fitted mesh's vertices (template topology)."""
        return read_obj_vertices(self.mesh)

    def write_mesh(self, topology: PolygonTopology, vertices: NDArray[np.float64], comment: str) -> None:
        """``mesh.obj`` in ``topology`` (the template's), naming ``mesh.mtl``."""
        write_obj(self.mesh, topology, vertices, comment=comment, mtllib=MTL)

    def write_textures(self, textures: Mapping[str, NDArray[np.float32]], materials: tuple[str, ...]) -> None:
        """The textures (material -> image, largest first) and ``mesh.mtl`` naming them; the
        ``materials`` without a texture (ICT's transparent overlay shells) are written
        transparent."""
        entries = material_library(TEXTURE_STEM, list(textures), materials)
        for material, image in textures.items():
            save_image(self.root / str(entries[material]), image)
        write_mtl(self.mtl, entries)

    def texture_files(self) -> dict[str, Path]:
        """material -> texture file, as ``mesh.mtl`` names them (empty without one)."""
        if not self.mtl.is_file():
            return {}
        return {m: self.root / f for m, f in read_mtl_textures(self.mtl).items()}

    def textured_mesh_files(self) -> list[str]:
        """``mesh.obj``, ``mesh.mtl`` and its textures, relative to the folder (an OBJ export)."""
        return [MESH, *self.texture_outputs()]

    def texture_outputs(self) -> list[str]:
        """What the texture stage wrote (``mesh.mtl`` and its textures), for the build state."""
        return [MTL, *(p.name for p in self.texture_files().values())]

    def save_landmarks_report(
        self,
        reference: str,
        views: Mapping[str, Any],
        *,
        left_out: Mapping[str, str] | None = None,
        model: str | None = None,
    ) -> None:
        """``landmarks.json``: the raw detections per view (box, score, points, match scores),
        the view correlation matching started from, the photographs left out (view -> why:
        no face found), which the fit stage then tries to place (:meth:`faceless`), and the
        landmark model that found them."""
        doc: dict[str, Any] = {"format": LANDMARKS_FORMAT, "reference": reference, "views": views}
        if model is not None:
            doc["model"] = model
        if left_out:
            doc["left_out"] = dict(left_out)
        atomic_write_json(self.landmarks, doc)

    def save_transfer_report(self, source: str, flagged: list[Any], marks: int) -> None:
        """``transfer.json``: the expression the marks came from (§5), how many, and those
        flagged for review (left out of the annotations)."""
        doc = {"format": TRANSFER_FORMAT, "source": source, "flagged": flagged, "marks": marks}
        atomic_write_json(self.transfer, doc)

    def load_transfer_report(self) -> dict[str, Any]:
        """``transfer.json`` as saved (an empty report when the marks were not transferred)."""
        if not self.transfer.is_file():
            return {"format": TRANSFER_FORMAT, "source": None, "flagged": [], "marks": 0}
        doc: dict[str, Any] = json.loads(self.transfer.read_text(encoding="utf-8"))
        return doc


@dataclass(frozen=True)
class ProjectFiles:
    """The paths of a project's files (see the module's layout).

    Attributes:
        root: the project folder.
    """

    root: Path

    @property
    def project_file(self) -> Path:
        return self.root / PROJECT_FILE

    @property
    def build_log(self) -> Path:
        return self.root / BUILD_LOG

    @property
    def expressions(self) -> Path:
        return self.root / "expressions"

    def expression(self, name: str) -> ExpressionFolder:
        """The folder of expression ``name`` (the name is not checked here: see Project)."""
        return ExpressionFolder(self.expressions / name)

    def photo(self, expression: str, file_name: str) -> Path:
        """Where ``facesynth add`` copies a photograph, relative to the project."""
        return Path("photos") / expression / file_name

    @property
    def subject(self) -> Path:
        """The Subject folder (``facesynth/subject@1``)."""
        return self.root / SUBJECT_DIR

    @property
    def rig(self) -> Path:
        """The rig folder (``facesynth/rig@1``)."""
        return self.root / RIG_DIR

    @property
    def design(self) -> Path:
        return self.root / DESIGN_FILE

    @property
    def design_paint(self) -> Path:
        return self.root / PAINT_FILE

    @property
    def timeline(self) -> Path:
        return self.root / TIMELINE_FILE

    @property
    def exports(self) -> Path:
        return self.root / EXPORTS_DIR
