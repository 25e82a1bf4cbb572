"""Tracking a face with the person's rig (issue 16, "Synthetic truth", "Real video", "Speed").

1. Synthetic truth: for several synthetic people (ICT identity modes), their rig (deformation
   transfer) makes a 60-frame sequence with known weights (six shapes the 68 marks see) and a
   head turning 20 degrees and nodding 8; the marks are the rig's landmark vertices projected
   (no rendering, no detector) with 0.3 px of noise. Printed: the mean absolute weight error
   over the active shapes and the worst head rotation error. Then the same sequence rendered
   (30 frames, 480 px, the people's procedural skin) and the marks found by the detector.
2. Real video: nersemble-074 (three synchronised views, neutral -> shout -> laugh), each view
   tracked alone and the three together on a synthetic person's rig (the actor is another
   person: the first frame calibrates the neutral and places the cameras): the marks'
   reprojection error per frame and how jawOpen follows the lips' opening as the detector
   measures it (correlation; the issue asks >= 0.9).
3. Speed: per frame, the landmark detector's time against the rig solve's, at the video's size
   and scaled to 640x480.

Run: ``.venv/bin/python benchmarks/accuracy_track.py``
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from facesynth.camera import Camera
from facesynth.expression import synthetic_subject
from facesynth.expression.io import save_subject
from facesynth.landmarks import detect_landmarks
from facesynth.paths import data_root
from facesynth.project import init_project
from facesynth.project.rig import rig_project
from facesynth.project.track import read_frames, track_frames
from facesynth.rig import ARKIT_NAMES, build_rig
from facesynth.rig.track import RigTracker
from facesynth.rotation import rodrigues, rotation_angle_deg
from facesynth.template import Template, load_template

ACTIVE = ("jawOpen", "mouthSmile_L", "mouthSmile_R", "eyeBlink_L", "browInnerUp_R", "mouthPucker")
FACING = np.diag([1.0, -1.0, -1.0])
NOISE_PX = 0.3
FRAMES = 60


def synthetic(template: Template, seed: int) -> tuple[float, float, float]:
    rig = build_rig(template, synthetic_subject(seed, template=template), correct=False).rig
    ids = np.asarray(template.landmarks68, dtype=np.int64)
    cam = Camera(R=np.eye(3), t=np.zeros(3), f=900.0, cx=320.0, cy=240.0, width=640, height=480)
    tracker = RigTracker(rig, ids, cam)
    rng = np.random.default_rng(seed)
    centre = rig.neutral[ids].mean(axis=0)
    errors, angles, times = [], [], []
    for k, s in enumerate(np.linspace(0.0, 1.0, FRAMES)):
        w = (
            {}
            if k == 0
            else {n: float(0.5 - 0.5 * np.cos(2 * np.pi * s * (1 + i % 3))) for i, n in enumerate(ACTIVE)}
        )
        R = FACING @ rodrigues(
            [np.radians(8.0 * np.sin(4 * np.pi * s)), np.radians(20.0 * np.sin(2 * np.pi * s)), 0.0]
        )
        c = (rig.vertices(w)[ids] - centre) @ R.T + np.array([0.0, 0.0, 60.0])
        marks = (
            900.0 * c[:, :2] / c[:, 2:] + np.array([320.0, 240.0]) + rng.normal(0.0, NOISE_PX, (len(ids), 2))
        )
        if k == 0:
            tracker.calibrate(marks)
            continue
        t0 = time.perf_counter()
        fit = tracker.fit(marks)
        times.append(time.perf_counter() - t0)
        got = dict(zip(rig.names, fit.weights, strict=True))
        errors.append(np.mean([abs(got[n] - w.get(n, 0.0)) for n in ACTIVE]))
        angles.append(rotation_angle_deg(fit.R, R))
    return float(np.mean(errors)), float(np.max(angles)), 1000.0 * float(np.median(times))


def rendered(
    template: Template, seed: int, skin: dict[str, np.ndarray], frames: int = 30, size: int = 480
) -> tuple[float, float]:
    """The same sequence rendered (the camera moving about the head by the head's motion) in
    ``skin`` (textures on the template's UVs), the marks found by the landmark detector."""
    from facesynth.render import TexturedMesh, render_textured
    from facesynth.synth.scan import lps_camera

    rig = build_rig(template, synthetic_subject(seed, template=template), correct=False).rig
    ids = np.asarray(template.landmarks68, dtype=np.int64)
    first = lps_camera(0.0, 0.0, size)
    tracker = RigTracker(rig, ids, first)
    errors, angles = [], []
    R0 = fit0 = np.eye(3)
    for k, s in enumerate(np.linspace(0.0, 1.0, frames)):
        w = (
            {}
            if k == 0
            else {n: float(0.5 - 0.5 * np.cos(2 * np.pi * s * (1 + i % 3))) for i, n in enumerate(ACTIVE)}
        )
        cam = lps_camera(20.0 * np.sin(2 * np.pi * s), 8.0 * np.sin(4 * np.pi * s), size)
        image, cover = render_textured(cam, TexturedMesh.from_template(template, rig.vertices(w)), skin)
        image = np.where(cover[..., None] > 0.5, image, 0.6)
        marks = detect_landmarks(image, model="mediapipe").points
        if k == 0:
            tracker.calibrate(marks)
            R0, fit0 = cam.R, tracker.fit(marks).R
            continue
        fit = tracker.fit(marks)
        got = dict(zip(rig.names, fit.weights, strict=True))
        errors.append(np.mean([abs(got[n] - w.get(n, 0.0)) for n in ACTIVE]))
        angles.append(rotation_angle_deg(fit.R @ fit0.T, cam.R @ R0.T))
    return float(np.mean(errors)), float(np.max(angles))


def main() -> None:
    template = load_template()
    print("synthetic truth (marks projected from the rig, 0.3 px noise):")
    for seed in range(4):
        err, ang, ms = synthetic(template, seed)
        print(
            f"  person {seed}: weight error {err:.3f} (mean abs, active shapes), "
            f"head {ang:.2f} deg worst, solve {ms:.1f} ms"
        )
    with tempfile.TemporaryDirectory() as tmp:
        # A real skin for the renders: UTwente subject1's neutral, built from its three photographs.
        from facesynth.images import load_image
        from facesynth.project import add_photos, build_project
        from facesynth.project.layout import ExpressionFolder

        ut = data_root() / "data" / "utwente-3cam" / "subject1" / "neutral"
        root = Path(tmp) / "ut"
        init_project(root, subject="ut")
        add_photos(root, "neutral", [ut / f"{v}.jpg" for v in ("left", "middle", "right")])
        build_project(root)
        folder = ExpressionFolder(root / "expressions" / "neutral")
        real = {m: np.asarray(load_image(f)) for m, f in folder.texture_files().items()}
        procedural = synthetic_subject(0, template=template, textures=True, texture_size=512)
        for label, skin in (
            ("UTwente subject1's texture", real),
            ("procedural skin", dict(procedural.expressions["neutral"].textures)),
        ):
            print(f"synthetic renders ({label}; the marks found by MediaPipe's detector):")
            for seed in range(3):
                err, ang = rendered(template, seed, skin)
                print(
                    f"  person {seed}: weight error {err:.3f} (mean abs, active shapes), "
                    f"head {ang:.2f} deg worst"
                )
    video = data_root() / "data" / "nersemble-074-video"
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "p"
        init_project(root, subject="s")
        save_subject(root / "subject", synthetic_subject(4, template=template), template)
        rig_project(root)
        print("\nreal video, nersemble-074 (another person's rig; the lips' opening: the detector's,")
        print("over the inter-ocular distance, averaged over the three views):")
        views = {
            v: list(read_frames(sorted(video.glob(f"{v}_f*.png")))[0]) for v in ("view0", "view1", "view2")
        }
        lips = []
        for k in range(len(views["view0"])):
            opening = []
            for frames in views.values():
                p = detect_landmarks(frames[k], model="mediapipe").points
                opening.append(
                    np.linalg.norm(p[62] - p[66]) / np.linalg.norm(p[36:42].mean(0) - p[42:48].mean(0))
                )
            lips.append(float(np.mean(opening)))
        runs = [((v,), [views[v]]) for v in views] + [(tuple(views), list(views.values()))]
        for names, frames_of in runs:
            rep = track_frames(root, frames_of, fps=10.0)
            jaw = rep.take.weights[:, ARKIT_NAMES.index("jawOpen")]
            corr = float(np.corrcoef(jaw, lips)[0, 1])
            per_frame = " ".join(f"{x:.1f}" for x in rep.rms_px)
            print(
                f"  {' + '.join(names)}: {len(rep.rms_px)} frames, {len(rep.lost)} lost, jawOpen vs lip "
                f"opening r = {corr:.3f}; marks' error per frame (px): {per_frame}"
            )
            if len(names) > 1:
                med = ", ".join(f"{n} {np.nanmedian(rep.view_rms_px[:, v]):.2f}" for v, n in enumerate(names))
                print(f"    median per view: {med}")
        print("\nspeed per frame (this machine):")
        frames = list(read_frames(sorted(video.glob("view0_f*.png")))[0])
        import cv2

        def vga(f: np.ndarray) -> np.ndarray:
            """The frame scaled to 480 rows and padded to 640 columns (its aspect kept)."""
            h, w = f.shape[:2]
            g = cv2.resize(f, (round(w * 480 / h), 480))
            pad = 640 - g.shape[1]
            return cv2.copyMakeBorder(g, 0, 0, pad // 2, pad - pad // 2, cv2.BORDER_REPLICATE)

        for label, fr in (("video size", frames), ("640x480", [vga(f) for f in frames])):
            rep = track_frames(root, [fr], fps=10.0)
            n = len(fr)
            d, s = 1000 * rep.seconds_detect / n, 1000 * rep.seconds_solve / n
            print(
                f"  {label} ({fr[0].shape[1]}x{fr[0].shape[0]}): detector {d:.1f} ms, rig solve {s:.1f} ms, "
                f"{1000 / (d + s):.1f} frames/s (solve {s / d:.2f}x the detector's cost)"
            )


if __name__ == "__main__":
    main()
