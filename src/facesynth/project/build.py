"""``facesynth build``: photographs to a textured Subject, every stage inspectable and resumable.

Per expression, in order (each writes DESIGN.md's formats into ``PROJECT/expressions/EXPR/``):

1. **landmarks** -> ``annotations.json`` (+ ``landmarks.json``: raw detections and match
   scores). Automatic (:mod:`facesynth.landmarks`) unless the folder already holds an
   ``annotations.json`` the build did not write: a user's (hand-made or corrected) annotations
   are used as given and never overwritten. With a calibration the photographs are undistorted
   first (``undistorted/VIEW.png``) and the annotations refer to those.
2. **pose** (§2.1) -> ``cameras.json``; marks reprojecting far worse than the rest are dropped
   and the pose recovered again (detected landmarks have outliers).
3. **fit** (§2.2–2.3) -> ``mesh.obj`` (template topology).
4. **texture** (§3) -> ``texture.png`` (skin) and ``texture_MATERIAL.png`` (eyes, teeth, ...),
   ``mesh.mtl`` naming them.

Then every built expression goes into ``PROJECT/subject/`` (``facesynth/subject@1``), which the
``blend`` and ``animate`` commands take.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from facesynth.annotations import Annotations, ImageInfo, PointAnnotation, load_annotations
from facesynth.camera_file import load_cameras, save_cameras
from facesynth.errors import DetectionError, FacesynthError, InsufficientDataError, ProjectError
from facesynth.fileio import atomic_write_bytes, atomic_write_json
from facesynth.images import load_image, save_image
from facesynth.lens import Calibration, Intrinsics, load_calibration, undistort_image
from facesynth.project.model import ExpressionEntry, Project, load_project
from facesynth.project.state import BuildState, digest_files, file_digest
from facesynth.template import Template, load_template

__all__ = ["STAGES", "BuildReport", "StageOutcome", "build_project", "hint_from_landmarks"]

F32 = NDArray[np.float32]
F64 = NDArray[np.float64]
STAGES = ("landmarks", "pose", "fit", "texture")
# Marks reprojecting worse than max(OUTLIER_MIN_PX, OUTLIER_MEDIAN_FACTOR x the median
# residual) after the first pose recovery are dropped before the second (for Gaussian noise the
# median 2D residual is about 1.18 sigma, so the factor 3 cuts at about 3.5 sigma).
OUTLIER_MIN_PX = 3.0
OUTLIER_MEDIAN_FACTOR = 3.0
ASSUMED_FOCAL_FACTOR = 1.2  # focal ~ 1.2 x the longer image side when guessing a view hint
# Focal lengths (x the longer image side) pose recovery is started from when none is known:
# from a wide-angle phone lens (about 0.8) to a portrait telephoto (about 3).
START_FOCAL_FACTORS = (0.9, 1.5, 2.5)
# The bundle adjustment holds each point within about this distance (cm) of the template
# (:func:`facesynth.pose.bundle.bundle_adjust`'s ``shape_sigma``): narrowly spaced views and
# detected landmarks leave the depth of the face trading off against the angles between the
# views. Measured on the UTwente rig (benchmarks/accuracy_rig.py): worst relative-rotation error
# over five expressions 3.97 deg without it, 1.82 deg at 0.5 cm (focal lengths unknown); with
# known focal lengths the depth is better determined and 1.0 cm is best (1.67 deg).
SHAPE_SIGMA_CM = 0.5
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


SHAPE_SIGMA_KNOWN_FOCAL_CM = 1.0


@dataclass(frozen=True)
class StageOutcome:
    """One stage of one expression: ``status`` is ``"done"``, ``"up to date"``, ``"kept"``
    (a user's annotations) or ``"failed"``; ``message`` says what it found or why it failed."""

    expression: str
    stage: str
    status: str
    seconds: float
    message: str = ""


@dataclass(frozen=True)
class BuildReport:
    """What a build did. ``failed`` maps each expression that could not be built to why."""

    outcomes: tuple[StageOutcome, ...]
    failed: Mapping[str, str]
    subject_dir: Path | None
    seconds: float

    @property
    def ok(self) -> bool:
        return not self.failed


class _Log:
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


def hint_from_landmarks(
    points68: F64, template: Template, width: int, height: int, focal_px: float | None = None
) -> tuple[float, float]:
    """(azimuth_deg, elevation_deg) of a photograph's camera from its 68 landmarks alone.

    A resection against the template (``cv2.solvePnP``: EPnP, then iterative refinement) with
    the principal point at the image centre and ``focal_px`` (default 1.2 x the longer side);
    the paper's solver only needs the rough direction (§2.1 starts from such a guess).
    """
    import cv2

    from facesynth.landmarks.annotate import IBUG_REFINE

    ids = np.array([i for i in range(68) if i not in IBUG_REFINE])
    pts = np.asarray(points68, dtype=np.float64)
    ids = ids[np.all(np.isfinite(pts[ids]), axis=1)]  # points left out by matching are NaN
    if len(ids) < 6:
        return 0.0, 0.0
    obj = template.vertices[template.landmarks68[ids]].astype(np.float64)
    img = pts[ids]
    f = ASSUMED_FOCAL_FACTOR * max(width, height) if focal_px is None else focal_px
    K = np.array([[f, 0, (width - 1) / 2], [0, f, (height - 1) / 2], [0, 0, 1.0]])
    ok, rvec, tvec = cv2.solvePnP(obj, img, K, None, flags=cv2.SOLVEPNP_EPNP)
    if ok:
        ok, rvec, tvec = cv2.solvePnP(obj, img, K, None, rvec, tvec, True, flags=cv2.SOLVEPNP_ITERATIVE)
    if not ok:
        return 0.0, 0.0
    R, _ = cv2.Rodrigues(rvec)
    centre = -R.T @ np.asarray(tvec, dtype=np.float64).ravel()
    d = centre - obj.mean(axis=0)
    d /= np.linalg.norm(d)
    return float(np.degrees(np.arctan2(d[0], d[2]))), float(np.degrees(np.arcsin(np.clip(d[1], -1.0, 1.0))))


class _Builder:
    def __init__(self, project: Project, log: _Log, template: Template) -> None:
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
        result, start = _robust_pose(ann, self.template, mode, known, exif=exif)
        ann2, dropped = _drop_outliers(ann, result.cameras, result.points, result.rms_px)
        if dropped:
            second, _ = _robust_pose(ann2, self.template, mode, known, first=dict(result.cameras), exif=exif)
            if second.ok:
                result = second
            else:
                dropped = 0
        save_cameras(folder / "cameras.json", result.to_camera_set())
        focal = ", ".join(f"{v} {c.f:.0f}" for v, c in result.cameras.items())
        return (
            f"RMS {result.rms_px:.2f} px (start: {start}), {dropped} outlier mark(s) dropped, "
            f"focal lengths {focal} px"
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
        from facesynth.render import TexturedMesh
        from facesynth.template.obj import read_obj_vertices
        from facesynth.texture import Photo
        from facesynth.texture.materials import extract_material_textures
        from facesynth.texture.parts import part_photos

        ann = load_annotations(folder / "annotations.json")
        cams = load_cameras(folder / "cameras.json").cameras
        vertices = read_obj_vertices(folder / "mesh.obj")
        mesh = TexturedMesh.from_template(self.template, vertices)
        photos = []
        for view in ann.images:
            path = ann.image_path(view)
            assert path is not None
            photos.append(Photo(name=view, camera=cams[view], image=load_image(path)))
        textures = extract_material_textures(
            mesh,
            photos,
            size=self.project.settings.texture_size,
            triangle_photos=part_photos(self.template, vertices, photos, triangles=mesh.triangles),
        )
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


def _robust_pose(
    ann: Annotations,
    template: Template,
    mode: str,
    known: Mapping[str, float] | None,
    first: Mapping[str, Any] | None = None,
    exif: Mapping[str, float] | None = None,
) -> tuple[Any, str]:
    """Pose recovery (§2.1 + bundle adjustment) from several starts; the best that succeeds.

    Detected landmarks in narrowly spaced views leave the focal lengths and the depth of the
    face weakly determined, and the paper's iteration, started far off, can settle in a wrong
    basin (a face 10 cm from the lens). So it is started from the view hints and from each
    photograph's resection against the template at a few focal lengths (or the known ones), and
    the solution reprojecting best is kept (a Huber loss of 2 px keeps stray marks from
    deciding). The points are held near the template's shape (:data:`SHAPE_SIGMA_CM`); EXIF
    focal lengths, where the photographs have them, are a prior (10 %) and one more start.
    """
    from facesynth.errors import InputError as _InputError
    from facesynth.pose import recover_pose
    from facesynth.pose.resection import resect_cameras

    kwargs: dict[str, Any] = {
        "focal_mode": mode,
        "known_focal_px": known,
        "loss": "huber",
        "loss_scale_px": 2.0,
        "max_rms_px": 20.0,
    }
    kwargs["shape_sigma"] = SHAPE_SIGMA_KNOWN_FOCAL_CM if known else SHAPE_SIGMA_CM
    if exif:
        kwargs["focal_prior_px"] = dict(exif)
    side = {v: max(i.width, i.height) for v, i in ann.images.items()}
    starts: list[tuple[str, Mapping[str, Any] | None]] = []
    if first is not None:
        starts.append(("previous solution", first))
    starts.append(("view hints", None))
    candidates: list[tuple[str, dict[str, float]]] = []
    if known:
        candidates.append(("resection", dict(known)))
    else:
        if exif and set(exif) == set(side):
            candidates.append(("resection, EXIF focal lengths", dict(exif)))
        candidates += [
            (f"resection, f = {k:g} x image size", {v: k * s for v, s in side.items()})
            for k in START_FOCAL_FACTORS
        ]
    for label, focal in candidates:
        try:
            starts.append((label, resect_cameras(ann, template.vertices, focal)))
        except _InputError:
            continue
    best, best_label, failures = None, "", []
    weak = None  # a solution whose focal length only the template's shape determines
    for label, cams in starts:
        result = recover_pose(ann, template, start_cameras=cams, **kwargs)
        if not result.ok:
            assert result.failure is not None
            failures.append(f"from {label}: {result.failure.reason} ({result.failure.message})")
            usable = result.failure.reason == "ill_conditioned" and bool(result.cameras)
            if usable and (weak is None or result.rms_px < weak[0].rms_px):
                weak = (result, label)
            continue
        if best is None or result.rms_px < best.rms_px - 1e-9:
            best, best_label = result, label
    if best is None and weak is not None:
        # Two views whose axes meet cannot fix a focal length (Hartley & Zisserman 2003, §19.4);
        # the shape prior still gives one, from the template's depth. Kept, and said.
        best = replace(weak[0], failure=None)
        best_label = f"{weak[1]}; the focal length is set by the template's shape, not the photographs"
    if best is None:
        raise InsufficientDataError("pose recovery failed from every start: " + "; ".join(failures))
    return best, best_label


def _drop_outliers(
    ann: Annotations, cameras: Mapping[str, Any], points: Mapping[int, F64], rms: float
) -> tuple[Annotations, int]:
    from dataclasses import replace

    residuals = [
        float(np.linalg.norm(cameras[v].project(points[p.vertex][None])[0] - xy))
        for p in ann.points
        if p.use == "pose" and p.vertex in points
        for v, xy in p.at.items()
    ]
    # A robust scale: a few stray marks must not raise the bar that is to catch them.
    limit = max(OUTLIER_MIN_PX, OUTLIER_MEDIAN_FACTOR * float(np.median(residuals))) if residuals else np.inf
    del rms
    kept, dropped = [], 0
    for p in ann.points:
        if p.use != "pose" or p.vertex not in points:
            kept.append(p)
            continue
        at = {}
        for view, xy in p.at.items():
            err = float(np.linalg.norm(cameras[view].project(points[p.vertex][None])[0] - xy))
            if err <= limit:
                at[view] = xy
            else:
                dropped += 1
        if len(at) >= 2:
            kept.append(replace(p, at=at))
        else:
            dropped += len(at)
    return replace(ann, points=tuple(kept)), dropped


def _user_annotated(project: Project) -> list[str]:
    """Expressions whose ``annotations.json`` the build did not write (made or edited by hand)."""
    out = []
    for name in project.expressions:
        folder = project.expression_dir(name)
        digest = file_digest(folder / "annotations.json")
        if digest is not None and digest != BuildState(folder / "build.json").recorded_output(
            "landmarks", "annotations.json"
        ):
            out.append(name)
    return out


def _check_expression(project: Project, entry: ExpressionEntry) -> None:
    if len(entry.photos) < 2:
        raise InsufficientDataError(
            f"expression {entry.name!r} has {len(entry.photos)} photograph(s); building a model needs at "
            "least 2 views of it (add more with facesynth add), or use facesynth locate for a single "
            "photograph of an expression already built"
        )
    for photo in entry.photos.values():
        if not project.photo_path(photo).is_file():
            raise ProjectError(
                f"expression {entry.name!r}: photograph {photo.path} is missing from the project"
            )


def build_project(
    root: str | Path,
    *,
    only: Sequence[str] | None = None,
    echo: Callable[[str], None] | None = None,
    progress: bool = False,
    template: Template | None = None,
) -> BuildReport:
    """Build every expression of a project (or those in ``only``), then its Subject.

    Stages already done with the same inputs are skipped; an expression that fails is reported
    in :attr:`BuildReport.failed` with the reason and the others still build. Nothing already
    saved is lost: each file is replaced atomically, user-made annotations are never
    overwritten.
    """
    start = time.perf_counter()
    project = load_project(root)
    names = list(project.expressions) if not only else list(only)
    for n in names:
        project.require(n)
    if not names:
        raise ProjectError(
            f"{project.root}: the project has no expressions yet (add photographs with facesynth add)"
        )
    tmpl = load_template() if template is None else template
    (project.root / "expressions").mkdir(parents=True, exist_ok=True)
    if progress and echo is not None:
        from tqdm import tqdm as _tqdm

        echo = _tqdm.write  # lines go above the progress bar, not through it

    log = _Log(project.root / "build.log", echo)
    builder = _Builder(project, log, tmpl)
    annotated = _user_annotated(project)
    if annotated:
        builder.transfer_source = project.neutral if project.neutral in annotated else annotated[0]
        log(
            f"annotations by hand: {', '.join(annotated)}; the others start from "
            f"{builder.transfer_source!r}'s (§5)"
        )
    source_digest = (
        file_digest(project.expression_dir(builder.transfer_source) / "annotations.json")
        if builder.transfer_source
        else None
    )
    settings = project.settings.to_json()
    outcomes: list[StageOutcome] = []
    failed: dict[str, str] = {}
    bar = None
    if progress:
        import sys

        from tqdm import tqdm

        bar = tqdm(total=len(names) * len(STAGES), desc="build", unit="stage", file=sys.stderr, leave=False)
    log(f"build of {project.subject!r}: {', '.join(names)}")
    for name in names:
        entry = project.expressions[name]
        folder = project.expression_dir(name)
        folder.mkdir(parents=True, exist_ok=True)
        state = BuildState(folder / "build.json")
        ann_path = folder / "annotations.json"
        try:
            _check_expression(project, entry)
            photos = builder.photo_files(entry)
            hints = {v: [p.azimuth_deg, p.elevation_deg] for v, p in entry.photos.items()}
            user_annotations = name in annotated
            transferring = builder.transfer_source is not None and not user_annotations
            source = [source_digest] if transferring else []
            # Each stage's inputs are digested just before it runs, after the stages before it.
            plan: list[
                tuple[str, Callable[[], str], list[str] | None, Callable[[ExpressionEntry, Path], str]]
            ] = [
                (
                    "landmarks",
                    partial(
                        digest_files,
                        photos,
                        [hints, builder.calibration_digest, settings["face_select"], *source],
                    ),
                    ["annotations.json", "transfer.json" if transferring else "landmarks.json"],
                    builder.landmarks,
                ),
                (
                    "pose",
                    partial(
                        digest_files,
                        [ann_path, *photos],
                        [settings["focal_mode"], builder.calibration_digest],
                    ),
                    ["cameras.json"],
                    builder.pose,
                ),
                (
                    "fit",
                    partial(
                        digest_files,
                        [ann_path, folder / "cameras.json", *photos],
                        [settings["prior"], settings["smoothing"], settings["stereo_points"]],
                    ),
                    ["mesh.obj"],
                    builder.fit,
                ),
                (
                    "texture",
                    partial(
                        digest_files,
                        [ann_path, folder / "cameras.json", folder / "mesh.obj", *photos],
                        [settings["texture_size"]],
                    ),
                    None,
                    builder.texture,
                ),
            ]
            for stage, inputs, outputs, run in plan:
                keep = stage == "landmarks" and user_annotations
                _run_stage(stage, name, inputs(), outputs, run, entry, folder, state, log, outcomes, keep)
                if bar is not None:
                    bar.update()
        except FacesynthError as exc:
            failed[name] = str(exc)
            log(f"{name}: FAILED: {exc}")
            outcomes.append(StageOutcome(name, "build", "failed", 0.0, str(exc)))
    if bar is not None:
        bar.close()
    subject_dir = _write_subject(project, tmpl, log)
    elapsed = time.perf_counter() - start
    log(f"build finished in {elapsed:.1f} s" + (f"; failed: {sorted(failed)}" if failed else ""))
    return BuildReport(tuple(outcomes), failed, subject_dir, elapsed)


def _run_stage(
    stage: str,
    name: str,
    inputs: str,
    outputs: list[str] | None,
    run: Callable[[ExpressionEntry, Path], str],
    entry: ExpressionEntry,
    folder: Path,
    state: BuildState,
    log: _Log,
    outcomes: list[StageOutcome],
    user_annotations: bool,
) -> None:
    if stage == "landmarks" and user_annotations:
        msg = "using annotations.json as given (not written by the build; it is never overwritten)"
        state.forget("landmarks")
        outcomes.append(StageOutcome(name, stage, "kept", 0.0, msg))
        log(f"{name}/{stage}: {msg}")
        return
    if state.up_to_date(stage, inputs):
        outcomes.append(StageOutcome(name, stage, "up to date", 0.0))
        log(f"{name}/{stage}: up to date")
        return
    t0 = time.perf_counter()
    try:
        msg = run(entry, folder)
    except FacesynthError as exc:
        state.forget(stage)
        raise type(exc)(f"{stage}: {exc}") from exc
    dt = time.perf_counter() - t0
    files = outputs
    if files is None:  # the texture stage: its files depend on the mesh's materials
        files = ["mesh.mtl"] + [
            ln.split(None, 1)[1]
            for ln in (folder / "mesh.mtl").read_text().splitlines()
            if ln.startswith("map_Kd ")
        ]
    state.record(stage, inputs, files, {"seconds": round(dt, 2), "summary": msg})
    outcomes.append(StageOutcome(name, stage, "done", dt, msg))
    log(f"{name}/{stage}: {msg} ({dt:.1f} s)")


def _write_subject(project: Project, template: Template, log: _Log) -> Path | None:
    """Gather every expression whose texture stage is recorded into ``PROJECT/subject/``."""
    from facesynth.expression.io import SUBJECT_FORMAT

    built = []
    for name in project.expressions:
        folder = project.expression_dir(name)
        state = BuildState(folder / "build.json")
        if "texture" in state.stages and (folder / "mesh.obj").is_file():
            built.append(name)
    if project.neutral not in built:
        log(f"subject: not written (the neutral {project.neutral!r} is not built yet)")
        return None
    out = project.root / "subject"
    out.mkdir(parents=True, exist_ok=True)
    entries: dict[str, Any] = {}
    for name in built:
        src = project.expression_dir(name)
        files: dict[str, str] = {}
        for line in (src / "mesh.mtl").read_text().splitlines():
            if line.startswith("newmtl "):
                material = line.split(None, 1)[1]
            elif line.startswith("map_Kd "):
                file = line.split(None, 1)[1]
                dest = f"{name}_{file}"
                atomic_write_bytes(out / dest, (src / file).read_bytes())
                files[material] = dest
        atomic_write_bytes(out / f"{name}.obj", (src / "mesh.obj").read_bytes())
        atomic_write_bytes(out / f"{name}_cameras.json", (src / "cameras.json").read_bytes())
        entries[name] = {"mesh": f"{name}.obj", "textures": files, "cameras": f"{name}_cameras.json"}
    doc = {
        "format": SUBJECT_FORMAT,
        "name": project.subject,
        "neutral": project.neutral,
        "expressions": entries,
    }
    atomic_write_json(out / "subject.json", doc)
    # Validate what was written by reading it back the way the other commands will.
    from facesynth.expression.io import load_subject

    load_subject(out)
    log(f"subject: {len(built)} expression(s) in {out}")
    return out
