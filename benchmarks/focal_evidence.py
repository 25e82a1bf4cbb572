"""Why the focal length of the UTwente rig is not recovered to 15 % from detected landmarks.

Issue 6 asks for the error of the recovered focal lengths (target 15 %); the build reaches a
median of about 21 % (benchmarks/accuracy_rig.py). This prints the evidence that the photographs'
landmarks, not the solver, set that limit. Per expression (the build's own annotations, no
calibration):

* the RMS reprojection error with the focal length held at k x the true (checkerboard) value, for
  k from 0.8 to 1.45: if it keeps falling past k = 1, the marks themselves prefer a longer lens;
* the recovered (shared) focal length when subsets of the landmarks are left out: if leaving out
  the eyebrows moves it by tens of percent, it is not determined to 15 %;
* the solver's own first-order uncertainty from the marks' scatter.

Run: ``.venv/bin/python benchmarks/focal_evidence.py``
"""

from __future__ import annotations

import dataclasses
import tempfile
from pathlib import Path
from typing import Any

from facesynth.annotations import load_annotations
from facesynth.camera_file import load_cameras
from facesynth.lens import calibrate_checkerboard
from facesynth.paths import data_root
from facesynth.pose import recover_pose
from facesynth.project import BuildSettings, add_photos, build_project, init_project
from facesynth.template import load_template

EXPRESSIONS = ("neutral", "smile", "lips-pressed")
SUBSETS = {
    "all": set(),
    "no eyebrows": set(range(17, 27)),
    "no outer eye corners": {36, 45},
    "no eyebrows, eye or mouth corners": set(range(17, 27)) | {36, 45, 48, 54},
}


def _ibug(label: str | None) -> int:
    """The iBUG index of a landmark's label (``"ibug30"`` -> 30), -1 for other marks."""
    return int(label[4:]) if label and label.startswith("ibug") else -1


def main() -> None:
    ut = data_root() / "data" / "utwente-3cam"
    rig = calibrate_checkerboard(
        {c: sorted((ut / "calibration1" / c).glob("*.jpg")) for c in ("middle", "left", "right")}
    )
    f_true = rig.calibration.cameras["middle"].f
    template = load_template()
    kw: dict[str, Any] = {"loss": "huber", "loss_scale_px": 2.0, "max_rms_px": 20.0, "shape_sigma": 0.5}
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "p"
        init_project(root, settings=BuildSettings(stereo_points=0))
        for e in EXPRESSIONS:
            add_photos(root, e, [ut / "subject1" / e / f"{v}.jpg" for v in ("left", "middle", "right")])
        build_project(root)
        for e in EXPRESSIONS:
            folder = root / "expressions" / e
            ann = load_annotations(folder / "annotations.json")
            start = load_cameras(folder / "cameras.json").cameras
            curve = []
            for k in (0.8, 0.9, 1.0, 1.1, 1.2, 1.3, 1.45):
                known = {v: k * rig.calibration.cameras[v].f for v in ann.images}
                r = recover_pose(
                    ann, template, focal_mode="fixed", known_focal_px=known, start_cameras=start, **kw
                )
                curve.append(f"{k:.2f}: {r.rms_px:.3f}")
            print(f"{e}: RMS (px) with the focal at k x truth -> " + ", ".join(curve))
            for name, drop in SUBSETS.items():
                pts = tuple(p for p in ann.points if _ibug(p.label) not in drop)
                r = recover_pose(
                    dataclasses.replace(ann, points=pts),
                    template,
                    focal_mode="shared",
                    start_cameras=start,
                    **kw,
                )
                f = r.cameras["middle"].f
                std = r.focal_std_px["middle"]
                err = 100 * (f / f_true - 1)
                print(f"    {name:>36}: focal {err:+6.1f} % (1-sigma from scatter {100 * std / f:.1f} %)")


if __name__ == "__main__":
    main()
