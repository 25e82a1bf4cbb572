"""The four stages of ``facesynth build`` for one expression: landmarks (or annotation transfer),
pose, fit, texture; each reads the files of the stages before it and writes its own
(:mod:`facesynth.project.build` runs them, decides which are up to date, and keeps the log).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from facesynth.annotations import Annotations, ImageInfo
from facesynth.camera import Camera
from facesynth.camera_file import CameraSet
from facesynth.errors import FacesynthError, InputError, InsufficientDataError, ProjectError
from facesynth.images import Photo, load_image, save_image
from facesynth.lens import Calibration, Intrinsics, load_calibration, undistort_image
from facesynth.pose import (
    FeatureTracks,
    PhotoPoseOptions,
    PhotoPoseResult,
    SessionPoseOptions,
    TrackBundleOptions,
    TrackedExpression,
    hint_from_landmarks,
    recover_photo_pose,
    recover_session_pose,
    refine_with_tracks,
)
from facesynth.pose.track_bundle import MIN_PHOTOS as TRACK_MIN_PHOTOS
from facesynth.project.layout import ExpressionFolder
from facesynth.project.model import ExpressionEntry, Project
from facesynth.project.state import digest_files, file_digest
from facesynth.project.tracks import head_tracks
from facesynth.template import Template
from facesynth.typing import F32, F64

if TYPE_CHECKING:
    from facesynth.fit import FitResult

__all__ = ["BuildLog", "Builder", "SessionPose", "StagePlan"]


@dataclass(frozen=True)
class StagePlan:
    """One stage of one expression, as the build runs it.

    Attributes:
        name: ``"landmarks"``, ``"pose"``, ``"fit"`` or ``"texture"``.
        inputs: digests what the stage reads (files and settings); called just before it runs,
            after the stages before it have written theirs.
        outputs: the files it writes (relative to the expression folder), recorded in the build
            state; for the texture stage, whose files depend on the mesh's materials and on which
            masks the user gave, a function called after it ran.
        run: the stage (a :class:`Builder` method); returns its one-line summary.
    """

    name: str
    inputs: Callable[[], str]
    outputs: tuple[str, ...] | Callable[[], list[str]]
    run: Callable[[ExpressionEntry, ExpressionFolder], str]


@dataclass(frozen=True)
class SessionPose:
    """What :meth:`Builder.session_pose` did: expression -> its one-line summary, expression ->
    why its cameras could not be recovered, and expression -> its figures for build.json."""

    summaries: Mapping[str, str]
    failed: Mapping[str, str]
    figures: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)


@dataclass(frozen=True)
class TrackAdjustment:
    """What :meth:`Builder.adjust_to_tracks` did, per expression: its cameras (adjusted, or the
    starting ones where the adjustment was not kept), a note for its summary, its figures."""

    cameras: dict[str, CameraSet]
    notes: dict[str, str]
    figures: dict[str, dict[str, Any]]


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


def _first_guess_reference(entry: ExpressionEntry, estimated: Mapping[str, tuple[float, float]]) -> str:
    """The view correlation matching starts from: the most frontal given hint, else a view
    named ``middle``, ``front`` (or the like), else, by the (azimuth, elevation) ``estimated``
    from each view's landmarks, the view that is frontal (the detector reads it best) and
    central in azimuth (the others' marks are re-matched to its along a chain of azimuth
    neighbours, shortest from the middle): the least ``|az| + |el| + |az - median az| / 2`` (at
    full weight every azimuth between 0 and the median would tie), over the views whose estimate
    succeeded (a failed resection reads as (0, 0)). (The
    middle photograph of the list was used before: of 16 photographs listed row by row, that
    was a 35 degree side view, whose re-matched marks cost the fit 0.45 mm on the LPS scan.
    Centrality breaks near-ties: UTwente's tongue-side middle and right photographs are 4.4 and
    4.1 degrees from frontal by their landmarks.)"""
    given = {v: p for v, p in entry.photos.items() if p.azimuth_deg is not None}
    if given:
        return min(given, key=lambda v: abs(given[v].azimuth_deg or 0.0) + abs(given[v].elevation_deg or 0.0))
    for preferred in ("middle", "centre", "center", "front", "frontal"):
        if preferred in entry.photos:  # named so by the user: a hint as good as any
            return preferred
    read = {v: e for v, e in estimated.items() if e != (0.0, 0.0)} or dict(estimated)
    middle = float(np.median([az for az, _ in read.values()]))
    return min(read, key=lambda v: abs(read[v][0]) + abs(read[v][1]) + 0.5 * abs(read[v][0] - middle))


# The build's consistency checks (issue 14): beyond these a result is reported with a warning
# (log, build.json, the command's output) rather than passed off as fine. Measured on real
# captures: the fit's marks reproject at 1.4-3.2 px RMS (UTwente at 1024 px, nersemble at 802
# px, i.e. up to 4 px per 1024), 4-20 % of the skin is unseen; photographs of two people gave
# 10.6 px and 93 %.
MAX_FIT_RMS_PX_PER_1024 = 6.0
MAX_UNSEEN_FRACTION = 0.5
# Focal lengths, in units of the photograph's longer side, that any real camera has: a fisheye
# is about 0.3, a phone 0.8-1.2, the rigs here 1.6-3; two people's photographs gave 0.19.
FOCAL_FACTOR_RANGE = (0.4, 15.0)
# Cameras adjusted to the tracks are not kept when the marks then reproject worse than this
# factor (plus a pixel) times their error under the landmarks' own solution: the marks and the
# tracks disagree on the geometry, and nothing says which is right.
TRACK_MAX_MARK_FACTOR = 2.0


class Builder:
    """Runs the stages of one project's expressions (one method per stage)."""

    def __init__(self, project: Project, log: BuildLog, template: Template) -> None:
        self.project, self.log, self.template = project, log, template
        self.calibration: Calibration | None = None
        # What the stage running now found suspicious (taken by the build after each stage).
        self.warnings: list[str] = []
        # The figures of the stage running now (numbers for build.json and --json), likewise.
        self.figures: dict[str, Any] = {}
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

    def take_findings(self) -> tuple[list[str], dict[str, Any]]:
        """(warnings, figures) of the stage that just ran, and none left for the next."""
        out = (self.warnings, self.figures)
        self.warnings, self.figures = [], {}
        return out

    def photo_files(self, entry: ExpressionEntry) -> list[Path]:
        return [self.project.photo_path(p) for p in entry.photos.values()]

    # --- stages --------------------------------------------------------------------------
    def plan(
        self, entry: ExpressionEntry, folder: ExpressionFolder, *, source_digest: str | None
    ) -> list[StagePlan]:
        """The four stages of ``entry``, each with what it reads (declared here, beside the
        methods that read it) and what it writes. ``source_digest``: the digest of the
        annotations the marks are transferred from (§5), or None when they are detected."""
        settings = self.project.settings.to_json()
        photos = self.photo_files(entry)
        views = list(entry.photos)
        hints = {v: [p.azimuth_deg, p.elevation_deg] for v, p in entry.photos.items()}
        source = [source_digest] if source_digest is not None else []
        calib = self.calibration_digest
        landmarks_extra = [hints, calib, settings["face_select"], *source]
        model = self.project.settings.resolved_landmark_model
        if model != "dlib":  # projects built before the setting keep their digests
            landmarks_extra.append(model)
        fit_masks = self.project.settings.fit_cuts_masks
        return [
            StagePlan(
                "landmarks",
                partial(digest_files, photos, landmarks_extra),
                (folder.annotations.name, (folder.transfer if source else folder.landmarks).name),
                self.landmarks,
            ),
            StagePlan(
                "pose",
                partial(
                    digest_files,
                    [folder.annotations, *photos],
                    [settings["focal_mode"], settings["feature_tracks"], calib],
                ),
                (folder.cameras.name,),
                self.pose,
            ),
            StagePlan(
                "fit",
                # The user's own masks are inputs (a replaced mask refits); the build's are outputs
                # of the stage that cuts them: this one when the fit pulls silhouettes.
                lambda: digest_files(
                    [
                        folder.annotations,
                        folder.cameras,
                        folder.landmarks,
                        *photos,
                        *folder.user_masks(views),
                    ],
                    [
                        settings["prior"],
                        settings["smoothing"],
                        settings["stereo_points"],
                        settings["person_masks"],
                        settings["silhouettes"],
                    ],
                ),
                lambda: [
                    folder.mesh.name,
                    folder.placed.name,
                    *(folder.build_masks(views) if fit_masks else []),
                ],
                self.fit,
            ),
            StagePlan(
                "texture",
                lambda: digest_files(
                    [
                        folder.annotations,
                        folder.cameras,
                        folder.mesh,
                        folder.placed,
                        *photos,
                        *(folder.mask_files(views) if fit_masks else folder.user_masks(views)),
                    ],
                    [
                        settings["texture_size"],
                        settings["person_masks"],
                        settings["texture_blend"],
                        settings["register_photos"],
                        settings["drop_occluders"],
                    ],
                ),
                lambda: [*folder.texture_outputs(), *([] if fit_masks else folder.build_masks(views))],
                self.texture,
            ),
        ]

    def views(
        self, entry: ExpressionEntry, folder: ExpressionFolder
    ) -> tuple[dict[str, ImageInfo], dict[str, F32]]:
        """The expression's photographs (undistorted when calibrated, written beside the
        annotations), and their image entries (paths relative to the annotations file)."""
        infos: dict[str, ImageInfo] = {}
        images: dict[str, F32] = {}
        for view, photo in entry.photos.items():
            image = load_image(self.project.photo_path(photo))
            h, w = image.shape[:2]
            intr = self.intrinsics(view)
            ref_path = folder.photo_reference(photo.path)
            if intr is not None:
                intr.check_size(w, h, f"{entry.name}/{Path(photo.path).name}")
                image = undistort_image(image, intr)
                save_image(folder.undistorted(view), image)
                ref_path = folder.undistorted_reference(view)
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

    def landmarks(self, entry: ExpressionEntry, folder: ExpressionFolder) -> str:
        from facesynth.landmarks import (
            consistent_views,
            detect_views,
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
        names = {v: f"{entry.name}/{Path(entry.photos[v].path).name}" for v in photos}
        found = detect_views(
            photos,
            names=names,
            select=self.project.settings.face_select,
            skip_faceless=True,
            model=self.project.settings.resolved_landmark_model,
        )
        if found.left_out:
            # A photograph without a face (a profile, a back view) is left out, and said; the
            # others are built if there are enough of them.
            if len(found.faces) < 2:
                raise InsufficientDataError(
                    f"a face was found in {len(found.faces)} of {len(photos)} photographs; building "
                    f"needs 2 or more ({'; '.join(found.left_out.values())})"
                )
            entry = replace(entry, photos={v: p for v, p in entry.photos.items() if v in found.faces})
            images = {v: i for v, i in images.items() if v in found.faces}
            photos = {v: p for v, p in photos.items() if v in found.faces}
        for view, image in photos.items():
            face = found.faces[view]
            detected[view] = face.points
            grays[view] = to_gray(image)
            raw[view] = {
                "box": face.box.tolist(),
                "score": face.score,
                "points": face.points.tolist(),
                "second_look": view in found.second_look,
            }
        half, search = scaled_window(float(np.median([d["box"][2] - d["box"][0] for d in raw.values()])))
        estimated = {
            view: hint_from_landmarks(detected[view], self.template, info.width, info.height, info.focal_px)
            for view, info in images.items()
        }
        ref = _first_guess_reference(entry, estimated)
        rough = {}
        for view in images:
            given = entry.photos[view].azimuth_deg
            rough[view] = given if given is not None else estimated[view][0]
        views = consistent_views(grays, detected, ref, azimuth_deg=rough, half_size=half, search_px=search)
        for view, photo in entry.photos.items():
            az, el = photo.azimuth_deg, photo.elevation_deg
            guessed = az is None or el is None
            if guessed:
                info = images[view]
                gaz, gel = hint_from_landmarks(
                    views.points[view], self.template, info.width, info.height, info.focal_px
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
        folder.save_landmarks_report(
            ref, raw, left_out=dict(found.left_out), model=self.project.settings.resolved_landmark_model
        )
        folder.save_annotations(ann)
        moved = [
            float(np.median(views.moved_px[v][views.replaced[v]])) for v in images if views.replaced[v].any()
        ]
        n_rep = sum(int(views.replaced[v].sum()) for v in images if v != ref)
        left = (
            f"; left out (no face found): {', '.join(sorted(found.left_out))}, see {folder.landmarks.name}"
            if found.left_out
            else ""
        )
        return (
            f"68 landmarks ({self.project.settings.resolved_landmark_model}) in {len(images)} views; "
            f"{n_rep} side-view points re-matched to {ref!r} "
            "by correlation" + (f" (median shift {np.median(moved):.1f} px)" if moved else "") + left
        )

    def transfer(self, entry: ExpressionEntry, folder: ExpressionFolder, source_name: str) -> str:
        """§5: the user's annotations of ``source_name`` carried over by correlation search."""
        from facesynth.landmarks import load_grays, to_gray, transfer_annotations, transfer_window

        source_folder = self.project.folder(source_name)
        src_path = source_folder.annotations
        source = source_folder.load_annotations()
        images, photos = self.views(entry, folder)
        if set(source.images) != set(images):
            raise ProjectError(
                f"annotation transfer from {source_name!r}: its views {sorted(source.images)} differ from "
                f"{entry.name!r}'s {sorted(images)}"
            )
        src_grays = load_grays(source, where=str(src_path), error=ProjectError)
        images = {
            v: replace(
                i, azimuth_deg=source.images[v].azimuth_deg, elevation_deg=source.images[v].elevation_deg
            )
            for v, i in images.items()
        }
        half_size, search_px = transfer_window(max(max(i.width, i.height) for i in images.values()))
        result = transfer_annotations(
            source,
            src_grays,
            {v: to_gray(p) for v, p in photos.items()},
            expression=entry.name,
            target_images=images,
            half_size=half_size,
            search_px=search_px,
        )
        folder.save_transfer_report(source_name, result.review(), len(result.marks))
        folder.save_annotations(result.annotations)
        conf = np.median([m.confidence for m in result.marks]) if result.marks else float("nan")
        return (
            f"transferred {len(result.marks)} marks from {source_name!r} (median confidence {conf:.2f}); "
            f"{len(result.flagged)} flagged for review in {folder.transfer.name} and left out"
        )

    def _pose_options(self, entry: ExpressionEntry, ann: Annotations) -> PhotoPoseOptions:
        known = None
        if self.calibration is not None:
            known = {v: self.intrinsics(v).f for v in ann.images}  # type: ignore[union-attr]
        photos = {v: self.project.photo_path(entry.photos[v]) for v in ann.images}
        return PhotoPoseOptions.for_photos(self.project.settings.focal_mode, known, photos)

    def pose(self, entry: ExpressionEntry, folder: ExpressionFolder) -> str:
        ann = folder.load_annotations()
        options = self._pose_options(entry, ann)
        solved = recover_photo_pose(ann, self.template, options)
        cameras = solved.to_camera_set()
        self.figures = {
            "rms_px": round(float(solved.pose.rms_px), 3),
            "outliers_dropped": solved.dropped,
            "focal_std_px": {v: round(x, 1) for v, x in solved.focal_std_px.items()},
            "focal_known": solved.focal_known,
        }
        tracked = ""
        if self.project.settings.feature_tracks:
            focal = "fixed" if solved.focal_known else self.project.settings.focal_mode
            adjusted = self.adjust_to_tracks(
                {entry.name: (entry, ann, cameras)}, TrackBundleOptions(focal=focal)
            )
            cameras = adjusted.cameras[entry.name]
            tracked = adjusted.notes[entry.name]
            self.figures["tracks"] = adjusted.figures[entry.name]
        folder.save_cameras(cameras)
        self._check_focal(cameras.cameras)
        self.figures["focal_px"] = {v: round(float(c.f), 1) for v, c in cameras.cameras.items()}
        return _pose_summary(solved) + tracked

    def adjust_to_tracks(
        self,
        expressions: Mapping[str, tuple[ExpressionEntry, Annotations, CameraSet]],
        options: TrackBundleOptions,
    ) -> TrackAdjustment:
        """The cameras of ``expressions`` adjusted to feature tracks between their photographs
        and to their marks (:func:`facesynth.pose.refine_with_tracks`), each expression's
        features looked for where the template, placed by the landmarks' cameras, covers its
        photographs. An adjustment that reprojects the marks far worse than the landmarks'
        solution is not kept."""
        tracked: dict[str, TrackedExpression] = {}
        for name, (entry, ann, cams) in expressions.items():
            if not options.rig and len(cams.cameras) < TRACK_MIN_PHOTOS:
                # Not worth looking for: they would not be used (refine_with_tracks says why).
                tracked[name] = TrackedExpression(cams, ann, FeatureTracks.none(tuple(cams.cameras)))
                continue
            folder = self.project.folder(name)
            images = {v: self.photo_image(entry, folder, v) for v in cams.cameras}
            tracked[name] = TrackedExpression(cams, ann, head_tracks(self.template, cams.cameras, images))
        result = refine_with_tracks(tracked, options)
        out = TrackAdjustment({}, {}, {})
        for name, (_, _, cams) in expressions.items():
            if name not in result.track_rms_px:
                out.cameras[name] = cams
                n = tracked[name].tracks.n_tracks
                why = [x.removeprefix(f"{name}: ") for x in result.notes]
                out.notes[name] = "; " + "; ".join(why or [f"{n} feature tracks: too few, cameras kept"])
                out.figures[name] = {
                    "tracks": n,
                    "kept": False,
                    "focal_std": {g: round(x, 4) for g, x in result.focal_std.items()},
                }
                continue
            marks = result.mark_rms_px[name]
            tr = result.track_rms_px[name]
            figures = {
                "tracks": result.tracks[name],
                "track_rms_px": [round(tr[0], 3), round(tr[1], 3)],
                "mark_rms_px": [round(marks[0], 3), round(marks[1], 3)],
                "focal_before_px": {v: round(f[0], 1) for v, f in result.focal_px[name].items()},
                "focal_std": {g: round(x, 4) for g, x in result.focal_std.items()},
            }
            if marks[1] > TRACK_MAX_MARK_FACTOR * marks[0] + 1.0:
                out.cameras[name] = cams
                out.notes[name] = (
                    f"; adjusted to {result.tracks[name]} feature tracks the marks reproject at "
                    f"{marks[1]:.2f} px (from {marks[0]:.2f}): not kept"
                )
                figures["kept"] = False
            else:
                out.cameras[name] = result.cameras[name]
                focal = sorted({round(c.f) for c in result.cameras[name].cameras.values()})
                out.notes[name] = (
                    f"; adjusted to {result.tracks[name]} feature tracks (RMS {tr[0]:.2f} -> {tr[1]:.2f} px; "
                    f"marks {marks[0]:.2f} -> {marks[1]:.2f} px), focal lengths "
                    + ", ".join(map(str, focal))
                    + " px"
                )
                figures["kept"] = True
            out.notes[name] += "".join(f"; {n}" for n in result.notes)
            out.figures[name] = figures
        return out

    def _check_focal(self, cameras: Mapping[str, Camera]) -> None:
        low, high = FOCAL_FACTOR_RANGE
        for view, cam in cameras.items():
            factor = cam.f / max(cam.width, cam.height)
            if not low <= factor <= high:
                self.warnings.append(
                    f"view {view!r}: a focal length of {cam.f:.0f} px ({factor:.2f} x the photograph's size) "
                    "is no real camera's: are the photographs of one person, in one expression, at one "
                    "moment?"
                )

    # --- the session's cameras (settings.camera_model other than "per-photo") --------------
    def session_inputs(self, entries: Mapping[str, ExpressionEntry]) -> str:
        """Digest of what the session's pose reads: every expression's annotations and
        photographs, the settings, the calibration and which expressions take part."""
        files: list[Path] = []
        for name, entry in entries.items():
            files += [self.project.folder(name).annotations, *self.photo_files(entry)]
        s = self.project.settings
        return digest_files(
            files, [s.focal_mode, s.camera_model, s.feature_tracks, self.calibration_digest, list(entries)]
        )

    def session_pose(self, entries: Mapping[str, ExpressionEntry]) -> SessionPose:
        """The pose stage of every expression at once, under the project's camera model
        (:func:`facesynth.pose.recover_session_pose`): each expression's own solution first
        (:func:`facesynth.pose.recover_photo_pose`, which also drops the outlying marks), then
        the joint one, whose cameras are saved. An expression whose own solution fails is
        reported and left out; when the joint solution fails its checks, each expression keeps
        its own cameras and the summary says why."""
        model = self.project.settings.camera_model
        starts: dict[str, PhotoPoseResult] = {}
        failed: dict[str, str] = {}
        exif: dict[str, Mapping[str, float]] = {}
        for name, entry in entries.items():
            folder = self.project.folder(name)
            try:
                ann = folder.load_annotations()
                options = self._pose_options(entry, ann)
                starts[name] = recover_photo_pose(ann, self.template, options)
            except FacesynthError as exc:
                failed[name] = f"pose: {exc}"
                continue
            if options.exif_focal_px:
                exif[name] = options.exif_focal_px
        summaries: dict[str, str] = {}
        if not starts:
            return SessionPose(summaries, failed)
        known = None
        if self.calibration is not None:
            known = {v: c.f for v, c in self.calibration.cameras.items()}
        why_alone = None
        if known is not None and model == "same-intrinsics":
            why_alone = "the calibration gives the intrinsics: nothing more to share"
        else:
            result = recover_session_pose(
                starts,
                self.template,
                SessionPoseOptions(
                    camera_model=model,
                    focal_mode="fixed" if known is not None else self.project.settings.focal_mode,
                    known_focal_px=known,
                    exif_focal_px=exif or None,
                ),
            )
            if result.failure is not None:
                why_alone = f"the joint solution was not kept: {result.failure.message}"
        cameras = {
            name: solved.to_camera_set() if why_alone is not None else result.camera_set(name)
            for name, solved in starts.items()
        }
        tracked = TrackAdjustment(cameras, dict.fromkeys(starts, ""), {})
        if self.project.settings.feature_tracks:
            tracked = self._session_tracks(entries, starts, cameras, why_alone is None, known is not None)
        for name, solved in starts.items():
            self.project.folder(name).save_cameras(tracked.cameras[name])
            if why_alone is not None:
                summaries[name] = f"{_pose_summary(solved)}; its own cameras ({why_alone})"
            else:
                focal = ", ".join(f"{v} {c.f:.0f}" for v, c in result.cameras[name].items())
                summaries[name] = (
                    f"{model} over {len(starts)} expression(s): RMS {result.expression_rms_px[name]:.2f} px "
                    f"(alone {result.start_rms_px[name]:.2f} px, start: {solved.start}), "
                    f"{solved.dropped} outlier mark(s) dropped, focal lengths {focal} px"
                    + (" (known)" if known is not None else " (shared by the session)")
                )
            summaries[name] += tracked.notes[name]
        return SessionPose(summaries, failed, {n: {"tracks": f} for n, f in tracked.figures.items()})

    def _session_tracks(
        self,
        entries: Mapping[str, ExpressionEntry],
        starts: Mapping[str, PhotoPoseResult],
        cameras: Mapping[str, CameraSet],
        joint: bool,
        known: bool,
    ) -> TrackAdjustment:
        """The session's cameras adjusted to feature tracks: together under the session's
        camera model when its joint solution was kept, else each expression alone."""
        s = self.project.settings
        focal = "fixed" if known else s.focal_mode
        inputs = {n: (entries[n], starts[n].annotations, cameras[n]) for n in starts}
        if joint:
            options = TrackBundleOptions(focal=focal, rig=s.camera_model == "fixed-rig")
            try:
                return self.adjust_to_tracks(inputs, options)
            except InputError as exc:  # e.g. an expression without the rig's reference camera
                why = f"; feature tracks not used ({exc})"
                return TrackAdjustment(dict(cameras), dict.fromkeys(starts, why), {})
        out = TrackAdjustment({}, {}, {})
        for name, one in inputs.items():
            alone = self.adjust_to_tracks({name: one}, TrackBundleOptions(focal=focal))
            out.cameras.update(alone.cameras)
            out.notes.update(alone.notes)
            out.figures.update(alone.figures)
        return out

    def fit(self, entry: ExpressionEntry, folder: ExpressionFolder) -> str:
        from facesynth.fit import (
            StereoRefineOptions,
            fit_annotations,
            refine_with_stereo,
            seat_inner_parts,
        )
        from facesynth.fit.eyelids import LINING_TOLERANCE_CM
        from facesynth.landmarks import load_grays

        ann_path = folder.annotations
        ann = folder.load_annotations()
        cams = folder.load_cameras()
        s = self.project.settings
        result = fit_annotations(
            ann, cams, self.template, smoothing=s.smoothing, prior=s.prior, refinements=2
        )
        n_stereo = 0
        fitted = ann
        if s.stereo_points and len(ann.images) >= 2:
            # §2.3 refinement with points found between the photographs (model-based stereo).
            grays = load_grays(ann, where=str(ann_path), error=ProjectError)
            options = StereoRefineOptions(points=s.stereo_points, smoothing=s.smoothing, prior=s.prior)
            stereo = refine_with_stereo(ann, cams, self.template, grays, result, options)
            result, n_stereo = stereo.fit, stereo.stereo_points
            fitted = stereo.annotations  # the marks less the detected jawline, plus the stereo points
        placed, placed_note = self.place_faceless(entry, folder, ann, cams, result.vertices)
        outline = ""
        if s.fit_cuts_masks:
            refined, outline = self.silhouettes(folder, fitted, cams, result, placed)
            if placed:
                # The photographs without a face were placed against the fit to the marks,
                # whose sides and back of the head are still the template's. Placed again
                # against the head the silhouettes shaped, their cameras err less, and the
                # texture takes them. (Cutting the silhouettes again with them cost 40 s of
                # the LPS profiles' build for 0.01 mm of the whole head's error.)
                placed, again = self.place_again(folder, ann, cams, refined.vertices, placed)
                outline += again
            result = refined
        parts = seat_inner_parts(self.template, result.vertices)
        seated, inside, lids = parts.teeth, parts.inside, parts.lids
        folder.write_mesh(self.template, parts.vertices, comment=f"{self.project.subject}: {entry.name}")
        last = result.stages[-1]
        side = max(max(i.width, i.height) for i in ann.images.values())
        limit = MAX_FIT_RMS_PX_PER_1024 * side / 1024
        if last.reprojection_rms_px > limit:
            self.warnings.append(
                f"the fit's marks reproject at {last.reprojection_rms_px:.1f} px RMS (more than "
                f"{limit:.1f} px): are the photographs of one person, in one expression, at one moment? "
                "Check the marks in the studio's annotate view"
            )
        moved = {k: v for k, v in seated.shift_cm.items() if v > 0}
        if seated.unseated:
            self.warnings.append(
                f"the {', '.join(seated.unseated)} show through the lips even moved "
                "6 cm back: the lips' fit is wrong; check the mouth's marks"
            )
        self.figures.update(
            {
                "constraints": last.constraints,
                "stereo_points": n_stereo,
                "reprojection_rms_px": round(float(last.reprojection_rms_px), 3),
                "teeth_shift_cm": {k: round(v, 3) for k, v in seated.shift_cm.items()},
                "mouth_inside_moved": inside.moved,
                "lid_vertices_inside_eyeballs": lids.inside_before,
                "socket_lining_lift_cm": {k: round(v, 3) for k, v in lids.lining_lift_cm.items()},
            }
        )
        teeth = _clause(
            "teeth moved back behind the lips",
            [f"{k.removeprefix('teeth_')} {v:.2f} cm" for k, v in moved.items()],
        ) + _clause(
            "the mouth's inside put back behind the lips",
            [
                f"{_INSIDE_LABELS.get(k, k)} {n} vertices, up to {10 * inside.depth_cm[k]:.1f} mm"
                for k, n in inside.moved.items()
                if n
            ],
        )
        lidded = _clause(
            "lids moved back over the eyeballs",
            [
                f"{k.removeprefix('eye_')} {n} vertices, up to {10 * lids.depth_cm[k]:.1f} mm"
                for k, n in lids.inside_before.items()
                if n
            ],
        ) + _clause(
            "eye sockets' linings put back around the eyeballs",
            [
                f"{k.removeprefix('eye_')} {10 * v:.1f} mm off"
                for k, v in lids.lining_lift_cm.items()
                if v > LINING_TOLERANCE_CM
            ],
        )
        return (
            f"{last.constraints} constraints ({n_stereo} from stereo between the photographs), marks "
            f"reproject at {last.reprojection_rms_px:.2f} px RMS{placed_note}{outline}{teeth}{lidded}"
        )

    def photo_image(self, entry: ExpressionEntry, folder: ExpressionFolder, view: str) -> F32:
        """A photograph as the stages see it (undistorted with a calibration)."""
        if self.calibration is not None and folder.undistorted(view).is_file():
            return load_image(folder.undistorted(view))
        return load_image(self.project.photo_path(entry.photos[view]))

    def place_faceless(
        self,
        entry: ExpressionEntry,
        folder: ExpressionFolder,
        ann: Annotations,
        cams: CameraSet,
        vertices: F64,
    ) -> tuple[list[Photo], str]:
        """Place each photograph the landmark stage left out (no face found) against the fitted
        model (:func:`facesynth.pose.place.place_photo`), nearest first: the one with the most
        agreeing matches is placed, then serves the next. Each round tries plain SIFT and, when
        that places none, ASIFT (a back view shares too little with the profiles for SIFT).
        Saves ``placed.json`` (also when there is nothing to place, so no stale placement
        survives); returns the placed photographs and a note for the stage's summary."""
        # landmarks.json is the landmark stage's: stale when the marks are the user's or
        # transferred, so a view marked since then is not placed again.
        faceless = {
            v: why for v, why in folder.faceless().items() if v in entry.photos and v not in ann.images
        }
        cameras: dict[str, Camera] = {}
        left_out: dict[str, str] = {}
        report: dict[str, Any] = {}
        out: list[Photo] = []
        if faceless:
            from facesynth.fit.silhouette import head_triangles
            from facesynth.pose.place import PLACE_TRIES, FeatureCache, place_photo
            from facesynth.texture.photos import load_photos

            known = load_photos(ann, cams, error=ProjectError)
            triangles = head_triangles(self.template)
            remaining = {v: self.photo_image(entry, folder, v) for v in faceless}
            cache: FeatureCache = {}
            while remaining:
                for options in PLACE_TRIES:
                    tries = {
                        v: place_photo(
                            image,
                            vertices,
                            triangles,
                            [*known, *out],
                            focal_px=self._focal_for(v, image, cams),
                            options=options,
                            name=v,
                            cache=cache,
                        )
                        for v, image in remaining.items()
                    }
                    good = [v for v, t in tries.items() if t.camera is not None]
                    if good:
                        break
                if not good:
                    for v, t in tries.items():
                        left_out[v] = f"{faceless[v]}; not placed: {t.failure}"
                        report[v] = {"matches": t.matches, "inliers": t.inliers}
                    break
                best = max(good, key=lambda v: tries[v].inliers)
                t = tries[best]
                assert t.camera is not None
                cameras[best] = t.camera
                out.append(Photo(name=best, camera=t.camera, image=remaining.pop(best)))
                report[best] = t.report()
            if left_out and self.project.settings.person_masks:
                out += self.place_by_outlines(
                    folder, [*known, *out], vertices, remaining, cams, cameras, left_out, report
                )
        folder.save_placed(cameras, left_out, report)
        if not faceless:
            return out, ""
        by_features = [v for v in cameras if report[v].get("features") != "outline"]
        by_outline = [v for v in cameras if report[v].get("features") == "outline"]
        note = f"; {len(cameras)} of {len(faceless)} photograph(s) without a face placed"
        if by_features:
            note += (
                " by feature matches ("
                + ", ".join(f"{v}: {report[v]['inliers']} matches agree" for v in by_features)
                + ")"
            )
        if by_outline:
            note += (
                (" and" if by_features else "")
                + " by the head's outline ("
                + ", ".join(f"{v}: IoU {report[v]['iou']:.3f}" for v in by_outline)
                + ")"
            )
        if left_out:
            note += f"; left out: {', '.join(sorted(left_out))} (see {folder.placed.name})"
        return out, note

    def place_by_outlines(
        self,
        folder: ExpressionFolder,
        placed: list[Photo],
        vertices: F64,
        remaining: dict[str, F32],
        cams: CameraSet,
        cameras: dict[str, Camera],
        left_out: dict[str, str],
        report: dict[str, Any],
    ) -> list[Photo]:
        """Place each of ``remaining`` (which no features placed) by its person's outline
        against the model (:func:`facesynth.fit.outline_place.place_by_outline`), the person
        the user's own mask where there is one, else cut by the colours of the person and the
        background in the ``placed`` photographs (their person masks are cut first). Updates
        ``cameras``, ``left_out`` and ``report``; returns the photographs placed."""
        from facesynth.fit.outline_place import place_by_outline
        from facesynth.fit.silhouette import head_triangles

        masked, _ = self.person_masks(folder, placed, vertices)
        triangles = head_triangles(self.template)
        chin = vertices[self.template.landmarks68[8]]
        users = set(folder.user_masks(list(remaining)))
        out = []
        for v, image in list(remaining.items()):
            h, w = image.shape[:2]
            given = folder.load_mask(v, w, h) if folder.mask(v) in users else None
            r = place_by_outline(
                image, vertices, triangles, chin, masked, focal_px=self._focal_for(v, image, cams),
                person=given,
            )  # fmt: skip
            if r.camera is None:
                left_out[v] = f"{left_out[v]}; nor by its outline: {r.failure}"
                report[v] = {**report.get(v, {}), "outline": r.report()}
                continue
            left_out.pop(v)
            cameras[v] = r.camera
            report[v] = r.report()
            out.append(Photo(name=v, camera=r.camera, image=remaining.pop(v)))
        return out

    def place_again(
        self,
        folder: ExpressionFolder,
        ann: Annotations,
        cams: CameraSet,
        vertices: F64,
        placed: list[Photo],
    ) -> tuple[list[Photo], str]:
        """Place each of ``placed`` again against ``vertices`` (a better model than the one they
        were placed against), in the order they were placed, each against the marked
        photographs and those placed again before it (as the first placement did: a camera not
        yet placed again would pull it toward its own error), with the features that placed it
        first tried first, or by its outline again if that placed it. One that is not placed
        this time keeps its camera. Updates
        ``placed.json``; returns the photographs and a note for the summary."""
        from facesynth.fit.outline_place import place_by_outline
        from facesynth.fit.silhouette import head_triangles
        from facesynth.pose.place import PLACE_TRIES, FeatureCache, place_photo
        from facesynth.rotation import rotation_angle_deg
        from facesynth.texture.photos import load_photos

        known = load_photos(ann, cams, error=ProjectError)
        triangles = head_triangles(self.template)
        cameras, left_out = folder.load_placed()
        report = folder.placed_report()
        cache: FeatureCache = {}
        out = list(placed)
        turned: dict[str, float] = {}
        for i, photo in enumerate(out):
            others = [*known, *out[:i]]
            first = report.get(photo.name, {})
            found: Camera | None = None
            if first.get("features") == "outline":
                # Its outline against the refined head's, the person cut by colour again
                # (or the user's own mask).
                mine = folder.mask(photo.name) in set(folder.user_masks([photo.name]))
                h, w = photo.image.shape[:2]
                again = place_by_outline(
                    photo.image, vertices, triangles, vertices[self.template.landmarks68[8]],
                    folder.with_masks(others), focal_px=photo.camera.f,
                    person=folder.load_mask(photo.name, w, h) if mine else None,
                )  # fmt: skip
                found, measured = again.camera, again.report()
            else:
                # The features that placed it first, first: a view ASIFT placed, SIFT seldom does.
                kinds = PLACE_TRIES[::-1] if first.get("features") == "asift" else PLACE_TRIES
                for options in kinds:
                    f = photo.camera.f
                    t = place_photo(
                        photo.image, vertices, triangles, others, focal_px=f, options=options,
                        name=photo.name, cache=cache,
                    )  # fmt: skip
                    if t.camera is not None:
                        break
                found, measured = t.camera, t.report()
            if found is None:
                continue
            turned[photo.name] = float(rotation_angle_deg(found.R, photo.camera.R))
            out[i] = replace(photo, camera=found)
            cameras[photo.name] = found
            report[photo.name] = {
                **measured,
                "first_placement": {k: v for k, v in first.items() if k != "first_placement"},
                "turned_when_placed_again_deg": round(turned[photo.name], 3),
            }
        folder.save_placed(cameras, left_out, report)
        if not turned:
            return out, "; placed again against the refined head: none"
        return out, (
            f"; {len(turned)} photograph(s) placed again against the refined head (turned by "
            + ", ".join(f"{v} {a:.1f}" for v, a in turned.items())
            + " degrees)"
        )

    def _focal_for(self, view: str, image: F32, cams: CameraSet) -> float:
        """The focal length (pixels) to place ``view`` with: its calibrated one, else the
        others' median scaled to its size (one camera, or a rig of identical ones)."""
        if self.calibration is not None and view in self.calibration.cameras:
            return float(self.calibration.cameras[view].f)
        ref = list(cams.cameras.values())
        f = float(np.median([c.f / max(c.width, c.height) for c in ref]))
        return f * float(max(image.shape[:2]))

    def placed_photos(self, entry: ExpressionEntry, folder: ExpressionFolder) -> list[Photo]:
        """The photographs the fit placed (``placed.json``), with their images."""
        return folder.placed_photos({v: self.project.photo_path(p) for v, p in entry.photos.items()})

    def photo_usage(self, entry: ExpressionEntry, folder: ExpressionFolder) -> dict[str, dict[str, Any]]:
        """Per photograph: the stages that used it and, where some did not, why (for ``build.json``)."""
        annotated = set(folder.load_annotations().images) if folder.annotations.is_file() else set()
        faceless = folder.faceless()
        placed, left_out = folder.load_placed()
        how = {v: r.get("features") for v, r in folder.placed_report().items()}
        fit_masks = self.project.settings.fit_cuts_masks
        out: dict[str, dict[str, Any]] = {}
        for v in entry.photos:
            if v in annotated:
                out[v] = {"used_by": ["landmarks", "pose", "fit", "texture"]}
            elif v in placed:
                by = "its outline" if how.get(v) == "outline" else "feature matches"
                fit = f"fit (placed by {by}" + ("; silhouettes)" if fit_masks else ")")
                out[v] = {
                    "used_by": [fit, "texture"],
                    "why_not": f"landmarks and pose: {faceless.get(v, 'no face found')}",
                }
            elif v in left_out:
                out[v] = {"used_by": [], "why_not": left_out[v]}
            elif v in faceless:
                out[v] = {"used_by": [], "why_not": faceless[v]}
        return out

    def silhouettes(
        self,
        folder: ExpressionFolder,
        ann: Annotations,
        cams: CameraSet,
        start: FitResult,
        placed: list[Photo],
    ) -> tuple[FitResult, str]:
        """Cut the person masks from the fit to the marks, then pull the model's outline onto
        theirs (:func:`facesynth.fit.silhouette.refine_with_silhouettes`). Returns the refined
        fit and a note for the stage's summary."""
        from facesynth.fit import SilhouetteOptions, refine_with_silhouettes, warp_template
        from facesynth.fit.silhouette import outline_point_targets
        from facesynth.texture.photos import load_photos

        photos = [*load_photos(ann, cams, error=ProjectError), *placed]
        photos, note = self.person_masks(folder, photos, start.vertices)
        masks = {p.name: p.mask for p in photos if p.mask is not None}
        cameras = {p.name: p.camera for p in photos}
        smoothing = self.project.settings.smoothing
        # dlib's jawline follows the face's outline as the head turns; MediaPipe's are fixed
        # surface points, inside the outline on a turned face's near side (LPS, 3 views: as
        # outline constraints they narrowed the cheek in a held-out view, 23.35 dB against
        # dlib's 25.91), so the person mask's outline alone places the outline then.
        jaw = folder.detected_jawlines() if self.project.settings.resolved_landmark_model == "dlib" else {}
        n_jaw = 0
        if jaw:
            # The detected jawline in every view says where the face's outline is (the stereo
            # refinement dropped it as fixed-vertex marks).
            outline = outline_point_targets(self.template, cams.cameras, start.vertices, jaw)
            held = {v: start.vertices[v] for v in start.targets}
            warp = warp_template(
                self.template, {**held, **outline}, smoothing=smoothing, base_vertices=start.vertices
            )
            start = replace(start, vertices=warp.vertices, targets={**start.targets, **outline}, warp=warp)
            n_jaw = len(outline)
        options = SilhouetteOptions(smoothing=smoothing)
        refined = refine_with_silhouettes(ann, self.template, cameras, masks, start, options)
        before = float(np.nanmedian(list(refined.iou_before.values())))
        after = float(np.nanmedian(list(refined.iou_after.values())))
        self.figures.update(
            {
                "outline_constraints": refined.marks_per_round[-1],
                "jawline_constraints": n_jaw,
                "head_iou_before": round(before, 4),
                "head_iou_after": round(after, 4),
            }
        )
        return refined.fit, (
            f"; {note.removeprefix('; ')}; silhouettes: {refined.marks_per_round[-1]} outline "
            f"constraints ({n_jaw} from the detected jawlines), head outline IoU above the chin "
            f"{before:.3f} -> {after:.3f} (median)"
        )

    def texture(self, entry: ExpressionEntry, folder: ExpressionFolder) -> str:
        from facesynth.texture.materials import template_textures
        from facesynth.texture.photos import load_photos

        photos = load_photos(folder.load_annotations(), folder.load_cameras(), error=ProjectError)
        photos += self.placed_photos(entry, folder)
        vertices = folder.read_vertices()
        masks = ""
        s = self.project.settings
        if s.fit_cuts_masks:
            photos, masks = folder.with_masks(photos), "; the fit's person masks"
        elif s.person_masks:
            photos, masks = self.person_masks(folder, photos, vertices)
        registered = ""
        from facesynth.texture.registration import MIN_PHOTOS

        if s.register_photos and len(photos) < MIN_PHOTOS:
            registered = f"; not registered (fewer than {MIN_PHOTOS} photographs)"
        elif s.register_photos:
            from facesynth.render import TexturedMesh
            from facesynth.texture.registration import register_photos

            reg = register_photos(TexturedMesh.from_template(self.template, vertices), photos)
            photos = reg.photos
            registered = (
                f"; photographs registered (median shift {np.median(list(reg.shift_px.values())):.1f} px, "
                f"colour disagreement {reg.rms_before:.3f} -> {reg.rms_after:.3f}"
                + (f"; kept as they were: {', '.join(reg.kept)}" if reg.kept else "")
                + ")"
            )
        _, textures = template_textures(
            self.template, vertices, photos, s.texture_size, blend=s.texture_blend, register=False,
            occluders=s.drop_occluders,
        )  # fmt: skip
        folder.write_textures({name: tex.texture for name, tex in textures.items()}, self.template.materials)
        first = next(iter(textures.values()))
        occluded = {k: n for k, n in first.occluded.items() if n}
        self.figures = {
            "textures": len(textures),
            "unseen_fraction": round(float(first.unseen_fraction), 4),
            "photos": len(photos),
            "occluded_triangles": occluded,
        }
        hidden = _clause(
            "skin covered in some photographs (hair, a collar) taken from those that see it bare",
            [f"{k} left out of {n} triangles" for k, n in occluded.items()],
        )
        if first.unseen_fraction > MAX_UNSEEN_FRACTION:
            self.warnings.append(
                f"{100 * first.unseen_fraction:.0f} % of the skin is seen in no photograph (more than "
                f"{100 * MAX_UNSEEN_FRACTION:.0f} %): the cameras or the fit are likely wrong, or the "
                "photographs are not of one person"
            )
        return (
            f"{len(textures)} texture(s) ({s.texture_blend} blend), {100 * first.unseen_fraction:.1f} % "
            f"of the skin's UV area unseen{masks}{registered}{hidden}"
        )

    def person_masks(
        self, folder: ExpressionFolder, photos: list[Photo], vertices: F64
    ) -> tuple[list[Photo], str]:
        """Each photograph with its person mask: the user's ``masks/VIEW.png`` as given, else cut
        from the photograph started from the fitted model (:func:`facesynth.masks.person_mask`)
        and saved there. The person for certain is the model's narrow face, within the hull of
        the photograph's marks (the pose marks of ``annotations.json``, jawline included;
        :func:`facesynth.masks.marked_face`) where it has some. Returns the photographs and a
        note for the stage's summary."""
        from facesynth.masks import marked_face, person_mask
        from facesynth.render import TexturedMesh, rasterize

        users = set(folder.user_masks([p.name for p in photos]))
        mesh = TexturedMesh.from_template(self.template, vertices)
        # The narrow face (no ears, no neck) is the person for certain: the template's ears and
        # neck reach past many people's outlines, and counted as certain they kept the wall
        # behind them in the mask (ear-shaped wall patches in the texture).
        face = mesh.triangles[np.all(mesh.triangles < self.template.regions["narrow_face"][1], axis=1)]
        marks = folder.load_annotations().points_for("pose")
        kept: list[float] = []
        out = []
        for photo in photos:
            cam = photo.camera
            if folder.mask(photo.name) in users:
                mask = folder.load_mask(photo.name, cam.width, cam.height)
            else:
                silhouette = rasterize(cam, mesh.vertices, mesh.triangles).mask
                core = rasterize(cam, mesh.vertices, face).mask
                on = [m.at[photo.name] for m in marks if photo.name in m.at]
                if len(on) >= 3:
                    held = core & marked_face(np.array(on), cam.width, cam.height)
                    core = held if held.any() else core
                cut = person_mask(photo.image, silhouette, core)
                mask = cut.mask
                kept.append(cut.silhouette_kept)
                folder.save_mask(photo.name, mask)
            out.append(replace(photo, mask=mask))
        note = f"; person masks: {len(users)} given" if users else "; person masks"
        if kept:
            share = 100 * float(np.median(kept))
            note += f", {len(kept)} cut (they keep {share:.0f} % of the model's silhouette)"
        return out, note


# How the build's summary names what seat_mouth_inside moved (of the gums and tongue, only the
# part above the bite).
_INSIDE_LABELS = {"mouth_socket": "socket", "gums_and_tongue": "upper gums"}


def _clause(label: str, items: list[str]) -> str:
    """``"; label (a, b)"`` for a stage's summary line, or ``""`` when there are no items."""
    return f"; {label} ({', '.join(items)})" if items else ""


def _pose_summary(solved: PhotoPoseResult) -> str:
    """The pose stage's one line for one expression solved alone."""
    result = solved.pose
    std = solved.focal_std_px  # empty when the focal lengths are known
    focal = ", ".join(
        f"{v} {c.f:.0f}" + (f" +- {std[v]:.0f}" if v in std else "") for v, c in result.cameras.items()
    )
    # The +- is the marks' scatter propagated (first order); detected landmarks also err
    # systematically, by more (benchmarks/accuracy_rig.py: 13-44 % on the UTwente rig).
    focal += " px (known)" if solved.focal_known else " px (+- from the marks' scatter only)"
    return (
        f"RMS {result.rms_px:.2f} px (start: {solved.start}), {solved.dropped} outlier mark(s) dropped, "
        f"focal lengths {focal}"
    )
