"""Camera recovery from automatic landmarks on real photographs, against a checkerboard rig.

The figures behind issue 6's first "Show" item. UTwente ``subject1``: three synchronised
cameras, five expressions. The true rig comes from ``calibration1/`` (OpenCV checkerboard
calibration, :func:`facesynth.lens.calibrate_checkerboard`). For each expression ``facesynth
build``'s landmark and pose stages run on the three photographs, in three settings:

* ``uncalibrated``: nothing known (no view hints, no intrinsics, lens distortion ignored), one
  unknown focal length shared by the three cameras (the build's default);
* ``uncalibrated-per-camera``: the same with each camera's focal length its own unknown (the
  paper's setting);
* ``known-intrinsics``: the calibration's focal lengths and distortion given (the photographs are
  undistorted first), the poses unknown.

and the session camera models (issue 13, ``settings.camera_model``), which solve the five
expressions together:

* ``same-intrinsics``: uncalibrated, one focal length shared by every photograph of the session;
* ``fixed-rig``: uncalibrated, moreover one rig (the cameras' poses relative to each other) for
  every expression;
* ``fixed-rig, known-intrinsics``: the rig shared, the calibration's intrinsics given;
* ``fixed-rig, undistorted``: a diagnostic. The photographs are undistorted with the
  calibration's lens model first but the focal length stays unknown: what the uncalibrated
  session would give with a lens free of distortion. It separates the part of the focal error
  that the lens's barrel distortion causes (which landmarks in the middle of the image cannot
  tell apart from perspective) from the rest.
* ``fixed-rig, self-calibrated``: uncalibrated, then each camera's focal length and radial
  distortion estimated from the feature tracks of the five expressions
  (:func:`facesynth.project.self_calibrate`) and the poses recovered again with them known, as
  with a calibration; the focal errors are those of the self-calibration.

Printed per expression: the error of the recovered rotation of the left and right cameras
relative to the middle one (degrees; the rig's are about 20 deg), and each focal length's error
(percent; not applicable with known intrinsics).

Run: ``.venv/bin/python benchmarks/accuracy_rig.py``
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from facesynth.camera_file import load_cameras
from facesynth.images import load_image, save_image
from facesynth.lens import Intrinsics, calibrate_checkerboard, save_calibration, undistort_image
from facesynth.paths import data_root
from facesynth.project import BuildSettings, add_photos, init_project, self_calibrate, set_calibration
from facesynth.project.build import build_project
from facesynth.rotation import rotation_angle_deg

EXPRESSIONS = ("neutral", "smile", "tongue-out", "tongue-side", "lips-pressed")
VIEWS = ("left", "middle", "right")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--expressions", nargs="*", default=list(EXPRESSIONS))
    args = parser.parse_args()
    ut = data_root() / "data" / "utwente-3cam"
    frames = {cam: sorted((ut / "calibration1" / cam).glob("*.jpg")) for cam in ("middle", "left", "right")}
    t0 = time.perf_counter()
    rig = calibrate_checkerboard(frames).calibration
    print(f"checkerboard calibration: {time.perf_counter() - t0:.1f} s")
    for name, intr in rig.cameras.items():
        print(f"  {name:>6}: f = {intr.f:7.1f} px, k1 = {intr.distortion[0]:+.3f}")
    truth = {
        side: rig.cameras[side].R_cam_rig @ rig.cameras["middle"].R_cam_rig.T  # type: ignore[operator, union-attr]
        for side in ("left", "right")
    }
    for side, R in truth.items():
        print(f"  {side} relative to middle: {float(rotation_angle_deg(R, np.eye(3))):.2f} deg")
    rigged = BuildSettings(camera_model="fixed-rig")
    # label -> (settings, calibrated, photographs undistorted beforehand)
    settings = {
        "uncalibrated": (BuildSettings(), False, False),
        "uncalibrated-per-camera": (BuildSettings(focal_mode="per-camera"), False, False),
        "known-intrinsics": (BuildSettings(), True, False),
        "same-intrinsics": (BuildSettings(camera_model="same-intrinsics"), False, False),
        "fixed-rig": (rigged, False, False),
        "fixed-rig, known-intrinsics": (rigged, True, False),
        "fixed-rig, undistorted": (rigged, False, True),
        "fixed-rig, self-calibrated": (rigged, False, False),
    }
    with tempfile.TemporaryDirectory() as tmp:
        save_calibration(Path(tmp) / "calibration.json", rig)
        rows: list[tuple[str, str, tuple[dict[str, float], dict[str, float]] | None, str]] = []
        for label, (s, calibrated, undistorted) in settings.items():
            root = Path(tmp) / label.replace(", ", "-")
            init_project(root, settings=s, calibration=Path(tmp) / "calibration.json" if calibrated else None)
            for expr in args.expressions:
                photos = [ut / "subject1" / expr / f"{v}.jpg" for v in VIEWS]
                if undistorted:
                    photos = [
                        _undistorted(p, rig.cameras[p.stem], Path(tmp) / "undistorted" / expr) for p in photos
                    ]
                add_photos(root, expr, photos)
            t0 = time.perf_counter()
            report = _pose_only(root)
            if label.endswith("self-calibrated"):
                # The cameras' focal lengths and distortion from the photographs' own tracks,
                # then the build again as with a calibration (facesynth self-calibrate --apply).
                found = self_calibrate(root)
                set_calibration(root, found.calibration)
                report = _pose_only(root)
            elapsed = time.perf_counter() - t0
            for expr in args.expressions:
                if expr in report and "skipped" not in report[expr]:
                    rows.append((label, expr, None, report[expr]))
                    continue
                cams = load_cameras(root / "expressions" / expr / "cameras.json").cameras
                rot = {
                    side: float(rotation_angle_deg(cams[side].R @ cams["middle"].R.T, truth[side]))
                    for side in ("left", "right")
                }
                foc = {v: 100.0 * (cams[v].f / rig.cameras[v].f - 1.0) for v in VIEWS}
                rows.append((label, expr, (rot, foc), ""))
            print(f"{label}: landmarks + pose for {len(args.expressions)} expressions in {elapsed:.1f} s")
    print()
    print(
        f"{'setting':>24} {'expression':>13} {'rot L':>7} {'rot R':>7} {'f L %':>7} {'f M %':>7} {'f R %':>7}"
    )
    for label, expr, res, why in rows:
        if res is None:
            print(f"{label:>24} {expr:>13}  failed: {why}")
            continue
        rot, foc = res
        focs = " ".join(f"{foc[v]:+7.1f}" for v in VIEWS) if "known" not in label else "    (known)"
        print(f"{label:>24} {expr:>13} {rot['left']:7.2f} {rot['right']:7.2f} {focs}")
    for label in settings:
        done = [r[2] for r in rows if r[0] == label and r[2] is not None]
        n_failed = sum(1 for r in rows if r[0] == label and r[2] is None)
        if not done:
            print(f"{label:>24}: every expression failed")
            continue
        errs = [max(rot.values()) for rot, _ in done]
        fe = [max(abs(x) for x in foc.values()) for _, foc in done]
        line = f"{label:>24}: worst rotation error {max(errs):.2f} deg, median {np.median(errs):.2f} deg"
        line += f", {n_failed} failed" if n_failed else ""
        if "known" not in label:
            line += f"; worst focal error {max(fe):.1f} %, median {np.median(fe):.1f} %"
        print(line)


def _undistorted(photo: Path, intrinsics: Intrinsics, folder: Path) -> Path:
    """``photo`` resampled as the calibration's ideal pinhole sees it, saved under ``folder``."""
    folder.mkdir(parents=True, exist_ok=True)
    out = folder / f"{photo.stem}.png"
    save_image(out, undistort_image(load_image(photo), intrinsics))
    return out


def _pose_only(root: Path) -> dict[str, str]:
    """Run the build's landmark and pose stages; returns the failures."""
    import facesynth.project.stages as stages_module

    real_fit, real_tex = stages_module.Builder.fit, stages_module.Builder.texture
    stages_module.Builder.fit = _Skip.run  # type: ignore[method-assign,assignment]
    stages_module.Builder.texture = _Skip.run  # type: ignore[method-assign,assignment]
    try:
        report = build_project(root)
    finally:
        stages_module.Builder.fit, stages_module.Builder.texture = real_fit, real_tex  # type: ignore[method-assign]
    return dict(report.failed)


class _Skip:
    @staticmethod
    def run(*_: object) -> str:
        from facesynth.errors import FacesynthError

        raise FacesynthError("skipped (benchmark measures the cameras only)")


if __name__ == "__main__":
    main()
