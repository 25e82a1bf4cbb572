"""The four stages of ``facesynth build`` for one expression: landmarks (or annotation transfer),
pose, fit, texture; each reads the files of the stages before it and writes its own
(:mod:`facesynth.project.build` runs them, decides which are up to date, and keeps the log).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from facesynth.annotations import Annotations, ImageInfo, PointAnnotation, load_annotations
from facesynth.camera_file import CameraSet, load_cameras, save_cameras
from facesynth.errors import DetectionError, ProjectError
from facesynth.fileio import atomic_write_bytes, atomic_write_json
from facesynth.images import load_image, save_image
from facesynth.lens import Calibration, Intrinsics, load_calibration, undistort_image
from facesynth.project.model import ExpressionEntry, Project
from facesynth.project.posing import ASSUMED_FOCAL_FACTOR, drop_outliers, hint_from_landmarks, robust_pose
from facesynth.project.state import file_digest
from facesynth.template import Template

__all__ = ["BuildLog", "Builder", "expression_photos", "hint_from_landmarks", "model_textures"]

if TYPE_CHECKING:
    from facesynth.render import TexturedMesh
    from facesynth.texture import AtlasTexture, Photo

F32 = NDArray[np.float32]
F64 = NDArray[np.float64]

# Detector score threshold of the second look at a view where no face was found while the other
# views of the expression have one (dlib's default is 0).
RETRY_THRESHOLD = -0.8
# Model-based stereo in the fit stage (facesynth.fit.stereo), tuned on the LPS scan rendered from
# five views (benchmarks/accuracy_scan_build.py): per-view correlation needed, triangulation
# RMS allowed, rounds of matching against the improving fit.
STEREO_MIN_SCORE = 0.8
STEREO_MAX_TRIANGULATION_PX = 2.0
STEREO_ROUNDS = 2
JAW_LABELS = frozenset(f"ibug{i}" for i in range(17))


def _stereo_sample(n: int) -> NDArray[np.int64]:
    """``n`` vertices of the narrow face (ICT 0-6705), the same every time."""
    from facesynth.fit.evaluate import NARROW_FACE

    face = np.asarray(NARROW_FACE, dtype=np.int64)
    rng = np.random.default_rng(0)
    out: NDArray[np.int64] = np.sort(rng.choice(face, size=min(n, len(face)), replace=False))
    return out


def expression_photos(ann: Annotations, cameras: CameraSet) -> list[Photo]:
    """The photographs an expression's annotations list, each with its recovered camera."""
    from facesynth.texture import Photo

    photos = []
    for view in ann.images:
        path = ann.image_path(view)
        if path is None:
            raise ProjectError(f"annotations: image {view!r} has no file path")
        photos.append(Photo(name=view, camera=cameras.cameras[view], image=load_image(path)))
    return photos


def model_textures(
    template: Template, vertices: F64, photos: list[Photo], size: int
) -> tuple[TexturedMesh, dict[str, AtlasTexture]]:
    """The mesh ``vertices`` (template topology) and its textures per material from ``photos``
    (§3, with the §3.4 part assignments: eyes and teeth frontal, ears from the side)."""
    from facesynth.render import TexturedMesh
    from facesynth.texture.materials import extract_material_textures
    from facesynth.texture.parts import part_photos

    mesh = TexturedMesh.from_template(template, vertices)
    textures = extract_material_textures(
        mesh,
        photos,
        size=size,
        triangle_photos=part_photos(template, vertices, photos, triangles=mesh.triangles),
    )
    return mesh, textures


class BuildLog:
    """Appends time-stamped lines to ``build.log`` and echoes them."""

    def __init__(self, path: Path, echo: Callable[[str], None] | None) -> None:
        self.path, self.echo = path, echo

    def __call__(self, line: str) -> None:
        stamp = time.strftime("%Y-%m-%d %H:%M:%S")
        with open(self.path, "a", encoding="utf-8") as fh:
            fh.write(f"{stamp}  {line}\n")
        if self.echo is not None:
            self.echo(line)


def _first_guess_reference(entry: ExpressionEntry) -> str:
    """The view correlation matching starts from: the most frontal given hint, else the first
    view (every view then is matched to it; any one works, a frontal one best)."""
    given = {v: p for v, p in entry.photos.items() if p.azimuth_deg is not None}
    if given:
        return min(given, key=lambda v: abs(given[v].azimuth_deg or 0.0) + abs(given[v].elevation_deg or 0.0))
    return _middle_view(entry)


def _middle_view(entry: ExpressionEntry) -> str:
    names = list(entry.photos)
    for preferred in ("middle", "centre", "center", "front", "frontal"):
        if preferred in names:
            return preferred
    return names[len(names) // 2]


class Builder:
    """Runs the stages of one project's expressions (one method per stage)."""

    def __init__(self, project: Project, log: BuildLog, template: Template) -> None:
        self.project, self.log, self.template = project, log, template
        self.calibration: Calibration | None = None
        # An expression the user annotated by hand: the others start from its marks (§5).
        self.transfer_source: str | None = None
        self.calibration_digest: str | None = None
        if project.calibration is not None:
            path = project.root / project.calibration
            self.calibration = load_calibration(path)
            self.calibration_digest = file_digest(path)

    # --- helpers -------------------------------------------------------------------------
    def intrinsics(self, view: str) -> Intrinsics | None:
        if self.calibration is None:
            return None
        if view not in self.calibration.cameras:
            raise ProjectError(
                f"calibration: no camera {view!r} (it has {sorted(self.calibration.cameras)}); name each "
                "photograph after its calibrated camera"
            )
        return self.calibration.cameras[view]

    def photo_files(self, entry: ExpressionEntry) -> list[Path]:
        return [self.project.photo_path(p) for p in entry.photos.values()]

    # --- stages --------------------------------------------------------------------------
    def views(self, entry: ExpressionEntry, folder: Path) -> tuple[dict[str, ImageInfo], dict[str, F32]]:
        """The expression's photographs (undistorted when calibrated, written beside the
        annotations), and their image entries (paths relative to the annotations file)."""
        infos: dict[str, ImageInfo] = {}
        images: dict[str, F32] = {}
        for view, photo in entry.photos.items():
            image = load_image(self.project.photo_path(photo))
            h, w = image.shape[:2]
            intr = self.intrinsics(view)
            ref_path = Path("..") / ".." / Path(photo.path)
            if intr is not None:
                intr.check_size(w, h, f"{entry.name}/{Path(photo.path).name}")
                image = undistort_image(image, intr)
                save_image(folder / "undistorted" / f"{view}.png", image)
                ref_path = Path("undistorted") / f"{view}.png"
            infos[view] = ImageInfo(
                name=view,
                width=w,
                height=h,
                azimuth_deg=photo.azimuth_deg or 0.0,
                elevation_deg=photo.elevation_deg or 0.0,
                path=ref_path.as_posix(),
                focal_px=None if intr is None else intr.f,
            )
            images[view] = image
        return infos, images

    def landmarks(self, entry: ExpressionEntry, folder: Path) -> str:
        from facesynth.landmarks import (
            FaceDetection,
            consistent_views,
            detect_faces,
            detect_landmarks,
            landmark_annotations,
            scaled_window,
            to_gray,
        )

        if self.transfer_source is not None and self.transfer_source != entry.name:
            return self.transfer(entry, folder, self.transfer_source)
        images, photos = self.views(entry, folder)
        detected: dict[str, F64] = {}
        grays: dict[str, F32] = {}
        raw: dict[str, Any] = {}
        select = self.project.settings.face_select
        faces: dict[str, FaceDetection] = {}
        missed: dict[str, DetectionError] = {}
        for view, image in photos.items():
            name = f"{entry.name}/{Path(entry.photos[view].path).name}"
            try:
                faces[view] = detect_landmarks(image, name=name, select=select)  # type: ignore[arg-type]
            except DetectionError as error:
                if "no face found" not in str(error):
                    raise
                missed[view] = error
        for view, exc in missed.items():
            # The same face at the same distance is in the other views: look again with the
            # detector's threshold lowered (turned or closed-eyed faces score low), accepting only
            # a face of about the size found elsewhere.
            if not faces:
                raise exc
            width = float(np.median([f.width for f in faces.values()]))
            near = [
                f
                for f in detect_faces(photos[view], threshold=RETRY_THRESHOLD)
                if 0.7 * width <= f.width <= 1.4 * width
            ]
            if not near:
                raise exc
            faces[view] = max(near, key=lambda f: f.score)
        for view, image in photos.items():
            face = faces[view]
            detected[view] = face.points
            grays[view] = to_gray(image)
            raw[view] = {
                "box": face.box.tolist(),
                "score": face.score,
                "points": face.points.tolist(),
                "second_look": view in missed,
            }
        ref = _first_guess_reference(entry)
        half, search = scaled_window(float(np.median([d["box"][2] - d["box"][0] for d in raw.values()])))
        rough = {}
        for view, info in images.items():
            given = entry.photos[view].azimuth_deg
            f_guess = info.focal_px or ASSUMED_FOCAL_FACTOR * max(info.width, info.height)
            rough[view] = (
                given
                if given is not None
                else hint_from_landmarks(detected[view], self.template, info.width, info.height, f_guess)[0]
            )
        views = consistent_views(grays, detected, ref, azimuth_deg=rough, half_size=half, search_px=search)
        for view, photo in entry.photos.items():
            az, el = photo.azimuth_deg, photo.elevation_deg
            guessed = az is None or el is None
            if guessed:
                info = images[view]
                f_guess = info.focal_px or ASSUMED_FOCAL_FACTOR * max(info.width, info.height)
                gaz, gel = hint_from_landmarks(
                    views.points[view], self.template, info.width, info.height, f_guess
                )
                az = gaz if az is None else az
                el = gel if el is None else el
            assert az is not None
            assert el is not None
            images[view] = replace(
                images[view], azimuth_deg=round(float(az), 2), elevation_deg=round(float(el), 2)
            )
            raw[view]["hint"] = "estimated from landmarks" if guessed else "given"
        ann = landmark_annotations(entry.name, images, views.points, self.template, reference=ref)
        for view in images:
            raw[view]["match_score"] = views.score[view].tolist()
            raw[view]["replaced"] = views.replaced[view].tolist()
        atomic_write_json(
            folder / "landmarks.json", {"format": "facesynth/landmarks@1", "reference": ref, "views": raw}
        )
        atomic_write_json(folder / "annotations.json", ann.to_json())
        moved = [
            float(np.median(views.moved_px[v][views.replaced[v]])) for v in images if views.replaced[v].any()
        ]
        n_rep = sum(int(views.replaced[v].sum()) for v in images if v != ref)
        return (
            f"68 landmarks in {len(images)} views; {n_rep} side-view points re-matched to {ref!r} "
            "by correlation" + (f" (median shift {np.median(moved):.1f} px)" if moved else "")
        )

    def transfer(self, entry: ExpressionEntry, folder: Path, source_name: str) -> str:
        """§5: the user's annotations of ``source_name`` carried over by correlation search."""
        from facesynth.landmarks import to_gray, transfer_annotations

        src_path = self.project.expression_dir(source_name) / "annotations.json"
        source = load_annotations(src_path)
        images, photos = self.views(entry, folder)
        if set(source.images) != set(images):
            raise ProjectError(
                f"annotation transfer from {source_name!r}: its views {sorted(source.images)} differ from "
                f"{entry.name!r}'s {sorted(images)}"
            )
        src_grays = {}
        for v in source.images:
            path = source.image_path(v)
            if path is None:
                raise ProjectError(f"{src_path}: image {v!r} has no file path")
            src_grays[v] = to_gray(load_image(path))
        images = {
            v: replace(
                i, azimuth_deg=source.images[v].azimuth_deg, elevation_deg=source.images[v].elevation_deg
            )
            for v, i in images.items()
        }
        side = max(max(i.width, i.height) for i in images.values())
        result = transfer_annotations(
            source,
            src_grays,
            {v: to_gray(p) for v, p in photos.items()},
            expression=entry.name,
            target_images=images,
            half_size=max(6, round(side / 85)),
            search_px=max(8, round(side / 40)),
        )
        atomic_write_json(
            folder / "transfer.json",
            {
                "format": "facesynth/transfer@1",
                "source": source_name,
                "flagged": result.review(),
                "marks": len(result.marks),
            },
        )
        atomic_write_json(folder / "annotations.json", result.annotations.to_json())
        conf = np.median([m.confidence for m in result.marks]) if result.marks else float("nan")
        return (
            f"transferred {len(result.marks)} marks from {source_name!r} (median confidence {conf:.2f}); "
            f"{len(result.flagged)} flagged for review in transfer.json and left out"
        )

    def pose(self, entry: ExpressionEntry, folder: Path) -> str:
        ann = load_annotations(folder / "annotations.json")
        known = None
        mode = self.project.settings.focal_mode
        if self.calibration is not None:
            known = {v: self.intrinsics(v).f for v in ann.images}  # type: ignore[union-attr]
            mode = "fixed"
        exif = None
        if known is None:
            from facesynth.images import exif_focal_px

            found = {v: exif_focal_px(self.project.photo_path(entry.photos[v])) for v in ann.images}
            exif = {v: f for v, f in found.items() if f is not None} or None
        result, start = robust_pose(ann, self.template, mode, known, exif=exif)
        ann2, dropped = drop_outliers(ann, result.cameras, result.points, result.rms_px)
        if dropped:
            second, _ = robust_pose(ann2, self.template, mode, known, first=dict(result.cameras), exif=exif)
            if second.ok:
                result = second
            else:
                dropped = 0
        cams = result.to_camera_set()
        std = {v: float(x) for v, x in result.focal_std_px.items() if np.isfinite(x)}
        if std and known is None:
            cams = replace(cams, extra={**cams.extra, "focal_std_px": std})
        save_cameras(folder / "cameras.json", cams)
        focal = ", ".join(
            f"{v} {c.f:.0f}" + (f" +- {std[v]:.0f}" if v in std and known is None else "")
            for v, c in result.cameras.items()
        )
        # The +- is the marks' scatter propagated (first order); detected landmarks also err
        # systematically, by more (benchmarks/accuracy_rig.py: 13-44 % on the UTwente rig).
        focal += " px (known)" if known is not None else " px (+- from the marks' scatter only)"
        return (
            f"RMS {result.rms_px:.2f} px (start: {start}), {dropped} outlier mark(s) dropped, "
            f"focal lengths {focal}"
        )

    def fit(self, entry: ExpressionEntry, folder: Path) -> str:
        from facesynth.export import write_obj
        from facesynth.fit import fit_annotations
        from facesynth.fit.stereo import stereo_points
        from facesynth.landmarks import reference_view, to_gray

        ann = load_annotations(folder / "annotations.json")
        cams = load_cameras(folder / "cameras.json")
        s = self.project.settings
        result = fit_annotations(
            ann, cams, self.template, smoothing=s.smoothing, prior=s.prior, refinements=2
        )
        n_stereo = 0
        if s.stereo_points and len(ann.images) >= 2:
            # §2.3 refinement with points found between the photographs (model-based stereo).
            # The detected jawline is dropped then: it follows the silhouette, and on a face
            # the detector reads poorly (a bald head, closed eyes) it wanders onto the ears,
            # while the stereo points cover the cheeks and chin where they really are.
            grays = {}
            for v in ann.images:
                path = ann.image_path(v)
                assert path is not None
                grays[v] = to_gray(load_image(path))
            base_points = tuple(p for p in ann.points if p.label not in JAW_LABELS)
            used = {p.vertex for p in base_points}
            sample = _stereo_sample(s.stereo_points)
            ref = reference_view(ann.images)
            side = max(max(i.width, i.height) for i in ann.images.values())
            for _ in range(STEREO_ROUNDS):
                found = stereo_points(
                    self.template,
                    result.vertices,
                    cams.cameras,
                    grays,
                    ref,
                    sample,
                    half_size=max(4, round(7 * side / 1024)),
                    search_px=max(6, round(12 * side / 1024)),
                    min_score=STEREO_MIN_SCORE,
                    max_triangulation_px=STEREO_MAX_TRIANGULATION_PX,
                )
                extra = tuple(
                    PointAnnotation(vertex=v, at=dict(at), use="refine", label=f"stereo{v}")
                    for v, at in found.at.items()
                    if v not in used
                )
                n_stereo = len(extra)
                refined = replace(ann, points=base_points + extra)
                result = fit_annotations(
                    refined, cams, self.template, smoothing=s.smoothing, prior=s.prior, refinements=1
                )
        write_obj(
            folder / "mesh.obj",
            self.template,
            result.vertices,
            comment=f"{self.project.subject}: {entry.name}",
            mtllib="mesh.mtl",
        )
        last = result.stages[-1]
        return (
            f"{last.constraints} constraints ({n_stereo} from stereo between the photographs), marks "
            f"reproject at {last.reprojection_rms_px:.2f} px RMS"
        )

    def texture(self, entry: ExpressionEntry, folder: Path) -> str:
        from facesynth.template.obj import read_obj_vertices

        photos = expression_photos(
            load_annotations(folder / "annotations.json"), load_cameras(folder / "cameras.json")
        )
        vertices = read_obj_vertices(folder / "mesh.obj")
        _, textures = model_textures(self.template, vertices, photos, self.project.settings.texture_size)
        lines = []
        for k, (name, tex) in enumerate(textures.items()):
            file = "texture.png" if k == 0 else f"texture_{name}.png"
            save_image(folder / file, tex.texture)
            lines.append(f"newmtl {name}\nKd 1 1 1\nmap_Kd {file}\n")
        for name in self.template.materials:
            if name not in textures:  # transparent overlay shells (eye occlusion, tear film)
                lines.append(f"newmtl {name}\nKd 1 1 1\nd 0\n")
        atomic_write_bytes(folder / "mesh.mtl", "\n".join(lines).encode())
        first = next(iter(textures.values()))
        return f"{len(textures)} texture(s), {100 * first.unseen_fraction:.1f} % of the skin's UV area unseen"
