"""Leave one view out on real photographs: issue 6's second "Show" item.

UTwente ``subject1``, per expression: ``facesynth build`` from the left and middle photographs
only (automatic landmarks, nothing known about the cameras), then the right camera is located
from the right photograph's landmarks alone (``facesynth locate``; focal length: the build's),
the model rendered into it and compared with the real right photograph over the face (the
polygon of its detected jawline and eyebrows): PSNR and SSIM, against the same for the untouched
template textured the same way, and the sharpness of the fit's render (mean gradient
magnitude in the inner face, render over photograph). The fit is textured twice: as the build
does (photographs registered to each other, multi-band blend) and as it did before issue 13
(the paper's blend of the photographs as the pose stage placed them). Side-by-side pictures
(photograph | fit | template) go to ``artifacts/holdout_EXPR.png``.

Run: ``.venv/bin/python benchmarks/accuracy_holdout.py [--expressions neutral smile ...]``
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from facesynth.paths import data_root
from facesynth.project import add_photos, build_project, init_project
from facesynth.project.holdout import holdout_check, save_side_by_side

EXPRESSIONS = ("neutral", "smile", "tongue-out", "tongue-side", "lips-pressed")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--expressions", nargs="*", default=list(EXPRESSIONS))
    parser.add_argument("--artifacts", default="artifacts")
    args = parser.parse_args()
    subject = data_root() / "data" / "utwente-3cam" / "subject1"
    out = Path(args.artifacts)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "p"
        init_project(root, subject="subject1")
        for e in args.expressions:
            add_photos(root, e, [subject / e / "left.jpg", subject / e / "middle.jpg"])
        t0 = time.perf_counter()
        report = build_project(root)
        print(
            f"build from left + middle, {len(args.expressions)} expressions: {time.perf_counter() - t0:.1f} s"
        )
        for e in args.expressions:
            if e in report.failed:
                print(f"{e}: build failed: {report.failed[e]}")
                continue
            r = holdout_check(root, e, subject / e / "right.jpg")
            plain = holdout_check(root, e, subject / e / "right.jpg", blend="paper", register=False)
            save_side_by_side(out / f"holdout_{e}.png", r.photo, r.renders, r.region)
            rows.append((e, r, plain.scores["fit"]))
    head = ("fit PSNR", "tmpl PSNR", "gain dB", "fit SSIM", "tmpl SSIM", "sharp", "paper PSNR", "sharp")
    print(f"{'expression':>13} " + " ".join(f"{h:>10}" for h in head) + f" {'pixels':>7}")
    for e, r, p in rows:
        f, t = r.scores["fit"], r.scores["template"]
        gain = f.psnr_db - t.psnr_db
        print(
            f"{e:>13} {f.psnr_db:10.2f} {t.psnr_db:10.2f} {gain:+10.2f} {f.ssim:10.3f} {t.ssim:10.3f} "
            f"{f.sharpness:10.3f} {p.psnr_db:10.2f} {p.sharpness:10.3f} {f.pixels:7d}"
        )
    print("sharp: the fit's render's inner-face gradient energy over the photograph's; paper: the")
    print("fit textured with the paper's blend, photographs as placed (before issue 13)")
    print(f"side-by-side pictures (photograph | fit | template) in {out}/holdout_*.png")


if __name__ == "__main__":
    main()
