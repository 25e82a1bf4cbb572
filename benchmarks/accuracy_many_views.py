"""Many photographs against few: does the texture get sharper with more views? (issue 13)

The LPS head scan (Lee Perry-Smith, CC BY 3.0) rendered with its own texture from 16 cameras
(azimuths -35 ... +35 deg, elevations -8 and +8 deg: dlib's detector gives up beyond about 40 deg
on this head) and, separately, from 3 of them. ``facesynth build`` runs on each set alone
(automatic landmarks, no view hints, no intrinsics: cameras and shape recovered, with their
errors of a few pixels). Each built model is then rendered into a held-out render (azimuth 10,
elevation 3; in neither set), its camera located from that image's landmarks
(:func:`facesynth.project.holdout.holdout_check`), textured with the paper's blend (§3.2) and
with the multi-band blend (the default), and compared with the held-out image over the face:
PSNR, SSIM and sharpness (mean gradient magnitude in the inner face, render over image; 1 is
as sharp). Pictures (image | fit | template) go to ``artifacts/many_views_N_BLEND.png``.

Run: ``.venv/bin/python benchmarks/accuracy_many_views.py [--size 512]``
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from facesynth.images import save_image
from facesynth.project import add_photos, build_project, init_project
from facesynth.project.holdout import holdout_check, save_side_by_side
from facesynth.synth.scan import lps_scene
from facesynth.texture import BLENDS

SIXTEEN = tuple((float(az), float(el)) for el in (-8, 8) for az in range(-35, 36, 10))
THREE = ((-25.0, 8.0), (5.0, -8.0), (25.0, 8.0))
HELD_OUT = (10.0, 3.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--size", type=int, default=512, help="render size, pixels (default 512)")
    parser.add_argument("--artifacts", default="artifacts")
    args = parser.parse_args()
    out = Path(args.artifacts)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    scene = lps_scene((*SIXTEEN, HELD_OUT), size=args.size)
    print(f"rendered {len(scene.photos)} views at {args.size}^2 in {time.perf_counter() - t0:.1f} s")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        files = {}
        for view, photo in zip((*SIXTEEN, HELD_OUT), scene.photos, strict=True):
            f = Path(tmp) / f"az{view[0]:.0f}_el{view[1]:.0f}.png"
            save_image(f, photo.image)
            files[view] = f
        for label, views in (("16", SIXTEEN), ("3", THREE)):
            root = Path(tmp) / f"lps{label}"
            init_project(root, subject="lps")
            add_photos(root, "neutral", [files[v] for v in views])
            t0 = time.perf_counter()
            report = build_project(root)
            built = time.perf_counter() - t0
            if report.failed:
                print(f"{label} views: build failed: {report.failed}")
                continue
            print(f"{label} views: built in {built:.1f} s")
            for blend in BLENDS:
                r = holdout_check(root, "neutral", files[HELD_OUT], blend=blend)
                save_side_by_side(out / f"many_views_{label}_{blend}.png", r.photo, r.renders, r.region)
                rows.append((label, blend, r.scores["fit"]))
    print(f"{'views':>5} {'blend':>10} {'PSNR':>7} {'SSIM':>6} {'sharpness':>9} {'coverage':>8}")
    for label, blend, s in rows:
        print(f"{label:>5} {blend:>10} {s.psnr_db:7.2f} {s.ssim:6.3f} {s.sharpness:9.3f} {s.coverage:8.3f}")


if __name__ == "__main__":
    main()
