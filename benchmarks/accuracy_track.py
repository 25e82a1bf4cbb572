"""Tracking a face with the person's rig (issue 16, "Synthetic truth", "Real video", "Speed").

1. Synthetic truth: for several synthetic people (ICT identity modes), their rig (deformation
   transfer) makes a 60-frame sequence with known weights (six shapes the 68 marks see) and a
   head turning 20 degrees and nodding 8; the marks are the rig's landmark vertices projected
   (no rendering, no detector) with 0.3 px of noise. Printed: the mean absolute weight error
   over the active shapes and the worst head rotation error. Then the same sequence rendered
   (30 frames, 480 px, in UTwente subject1's texture and in a procedural skin), the marks found
   by the detector, tracked on the marks alone and with the photometric refinement.
2. Real video: nersemble-074 (three synchronised views, neutral -> shout -> laugh), each view
   tracked alone and the three together, on the actor's own rig (their neutral built from the
   first frame's three views) and on a synthetic person's (retargeting), with the focal length
   guessed and with the build's cameras (the first frame calibrates the neutral and places the
   cameras): the marks' reprojection error per frame and how jawOpen follows the mouth's
   opening measured from the frames' pixels (correlation; the issue asks >= 0.9).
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
from facesynth.rig.photometric import PhotometricOptions, SurfaceSamples
from facesynth.rig.track import RigTracker, TrackOptions
from facesynth.rotation import rodrigues, rotation_angle_deg
from facesynth.template import Template, load_template

ACTIVE = ("jawOpen", "mouthSmile_L", "mouthSmile_R", "eyeBlink_L", "browInnerUp_R", "mouthPucker")
FACING = np.diag([1.0, -1.0, -1.0])
NOISE_PX = 0.3
PHOTOMETRIC = TrackOptions(photometric=PhotometricOptions())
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
    template: Template,
    seed: int,
    skin: dict[str, np.ndarray],
    frames: int = 30,
    size: int = 480,
    photometric: bool = False,
) -> tuple[float, float, float, float]:
    """The same sequence rendered (the camera moving about the head by the head's motion) in
    ``skin`` (textures on the template's UVs), the marks found by the landmark detector, with
    the photometric refinement or without. Returns the weights' error, the head's worst and
    mean error (degrees), and the solve's median time (ms)."""
    from facesynth.render import TexturedMesh, render_textured
    from facesynth.synth.scan import lps_camera

    rig = build_rig(template, synthetic_subject(seed, template=template), correct=False).rig
    ids = np.asarray(template.landmarks68, dtype=np.int64)
    # The tracker's camera at the origin (the head's pose in its frame); the renders' cameras
    # move about the head, so the head's turn is compared frame to frame in each's own.
    first = lps_camera(0.0, 0.0, size).replace(R=np.eye(3), t=np.zeros(3))
    options = TrackOptions(photometric=PhotometricOptions() if photometric else None)
    surface = (
        SurfaceSamples.draw(
            rig, template.triangles, template.region("narrow_face"), PhotometricOptions().samples
        )
        if photometric
        else None
    )
    tracker = RigTracker(rig, ids, first, options, surface=surface)
    errors, angles, times = [], [], []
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
            tracker.calibrate(marks, [image])
            R0, fit0 = cam.R, tracker.fit(marks, [image]).R
            continue
        t0 = time.perf_counter()
        fit = tracker.fit(marks, [image])
        times.append(time.perf_counter() - t0)
        got = dict(zip(rig.names, fit.weights, strict=True))
        errors.append(np.mean([abs(got[n] - w.get(n, 0.0)) for n in ACTIVE]))
        angles.append(rotation_angle_deg(fit.R @ fit0.T, cam.R @ R0.T))
    return (
        float(np.mean(errors)),
        float(np.max(angles)),
        float(np.mean(angles)),
        1000.0 * float(np.median(times)),
    )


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
                for photometric in (False, True):
                    err, worst, mean, ms = rendered(template, seed, skin, photometric=photometric)
                    how = "marks + photometric" if photometric else "marks alone"
                    print(
                        f"  person {seed}, {how}: weight error {err:.3f} (mean abs, active shapes), "
                        f"head {worst:.2f} deg worst, {mean:.2f} mean; solve {ms:.0f} ms"
                    )
    video = data_root() / "data" / "nersemble-074-video"
    with tempfile.TemporaryDirectory() as tmp:
        from facesynth.camera_file import load_cameras
        from facesynth.landmarks.evaluate import mouth_opening
        from facesynth.project import add_photos, build_project

        views = {
            v: list(read_frames(sorted(video.glob(f"{v}_f*.png")))[0]) for v in ("view0", "view1", "view2")
        }
        # The actor's own project: their relaxed face, frame 1 of the three views, built as
        # photographs (which also recovers the cameras' focal length).
        own = Path(tmp) / "own"
        init_project(own, subject="n074")
        add_photos(own, "neutral", [video / f"{v}_f001.png" for v in views])
        t0 = time.perf_counter()
        build_project(own)
        rig_project(own)
        built = load_cameras(own / "expressions" / "neutral" / "cameras.json")
        cams = [built.cameras[f"{v}_f001"] for v in views]
        print(
            f"\nreal video, nersemble-074: the actor's neutral built from frame 1's three views and "
            f"rigged in {time.perf_counter() - t0:.1f} s (focal length {cams[0].f:.0f} px)"
        )
        other = Path(tmp) / "other"
        init_project(other, subject="s")
        save_subject(other / "subject", synthetic_subject(4, template=template), template)
        rig_project(other)
        # The mouth's opening measured from the frames' pixels (the dark cavity between nose
        # and chin), the mean over the three views: not the detector's lips, which miss the
        # shout's first frames in view0.
        opening = np.mean(
            [
                [mouth_opening(f, detect_landmarks(f, model="mediapipe").points) for f in fr]
                for fr in views.values()
            ],
            axis=0,
        )
        print("  the mouth's opening per frame (pixels):", " ".join(f"{x:.2f}" for x in opening))
        runs = [((v,), [views[v]]) for v in views] + [(tuple(views), list(views.values()))]
        for rig_label, root in (("the actor's own rig", own), ("another person's rig", other)):
            for cam_label, given in (("focal guessed", None), ("the build's cameras", cams)):
                print(f"  {rig_label}, {cam_label}:")
                for names, frames_of in runs:
                    chosen = None if given is None else [given[list(views).index(n)] for n in names]
                    rep = track_frames(root, frames_of, fps=10.0, cameras=chosen)
                    photo = track_frames(root, frames_of, fps=10.0, cameras=chosen, options=PHOTOMETRIC)
                    r_photo = float(
                        np.corrcoef(photo.take.weights[:, ARKIT_NAMES.index("jawOpen")], opening)[0, 1]
                    )
                    jaw = rep.take.weights[:, ARKIT_NAMES.index("jawOpen")]
                    corr = float(np.corrcoef(jaw, opening)[0, 1])
                    per_frame = " ".join(f"{x:.1f}" for x in rep.rms_px)
                    print(
                        f"    {' + '.join(names)}: jawOpen vs the mouth's opening r = {corr:.3f} "
                        f"(photometric {r_photo:.3f}), {len(rep.lost)} lost; marks' error per frame "
                        f"(px): {per_frame}"
                    )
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
            for how, opts in (("marks alone", None), ("marks + photometric", PHOTOMETRIC)):
                rep = track_frames(other, [fr], fps=10.0, options=opts)
                n = len(fr)
                d, s = 1000 * rep.seconds_detect / n, 1000 * rep.seconds_solve / n
                print(
                    f"  {label} ({fr[0].shape[1]}x{fr[0].shape[0]}), {how}: detector {d:.1f} ms, "
                    f"rig solve {s:.1f} ms, {1000 / (d + s):.1f} frames/s (solve {s / d:.2f}x the "
                    "detector's cost)"
                )


if __name__ == "__main__":
    main()
