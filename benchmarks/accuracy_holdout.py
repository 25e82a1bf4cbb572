"""Leave one view out on real photographs: issue 6's second "Show" item.

UTwente ``subject1``, per expression, and ``nersemble-038`` (one laugh, three simultaneous views):
``facesynth build`` from the left and middle (centre) photographs only (automatic landmarks,
nothing known about the cameras), then the right camera is located from the right
photograph's landmarks alone (``facesynth locate``; focal length: the build's),
the model rendered into it and compared with the real right photograph over the face (the
polygon of its detected jawline and eyebrows): PSNR and SSIM, against the same for the untouched
template textured the same way, the sharpness of the fit's render (mean gradient
magnitude in the inner face, render over photograph) and the head outline's IoU above the chin
against the held-out photograph's person mask (cut without any model). Built twice: as the
build does (silhouettes in the fit) and fitted to the marks and stereo points alone. The
marks-only fit is also textured as the build did before issue 13 (the paper's blend of the
photographs as the pose stage placed them). Side-by-side pictures (photograph | marks-only |
fit | template, the person mask outlined in blue) go to ``artifacts/holdout_EXPR.png``.

Run: ``.venv/bin/python benchmarks/accuracy_holdout.py [--expressions neutral smile ...]``
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from facesynth.paths import data_root
from facesynth.project import BuildSettings, add_photos, build_project, init_project
from facesynth.project.holdout import holdout_check, save_side_by_side

EXPRESSIONS = ("neutral", "smile", "tongue-out", "tongue-side", "lips-pressed")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--expressions", nargs="*", default=list(EXPRESSIONS))
    parser.add_argument("--artifacts", default="artifacts")
    args = parser.parse_args()
    ut = data_root() / "data" / "utwente-3cam" / "subject1"
    ner = data_root() / "data" / "nersemble-038"
    # expression -> (photographs to build from, the held-out photograph)
    cases = {
        e: ([ut / e / "left.jpg", ut / e / "middle.jpg"], ut / e / "right.jpg") for e in args.expressions
    }
    cases["nersemble-038"] = ([ner / "view0_left.png", ner / "view1_center.png"], ner / "view2_right.png")
    out = Path(args.artifacts)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        reports = {}
        for label, silhouettes in (("outline", True), ("marks", False)):
            root = Path(tmp) / label
            init_project(root, subject="holdout", settings=BuildSettings(silhouettes=silhouettes))
            for e, (train, _) in cases.items():
                add_photos(root, e, train)
            t0 = time.perf_counter()
            reports[label] = build_project(root)
            print(f"build ({label}), {len(cases)} expressions: {time.perf_counter() - t0:.1f} s")
        for e, (_, held) in cases.items():
            failed = [label for label, rep in reports.items() if e in rep.failed]
            if failed:
                print(f"{e}: build failed ({failed}): {[reports[f].failed[e] for f in failed]}")
                continue
            r = holdout_check(Path(tmp) / "outline", e, held)
            marks = holdout_check(Path(tmp) / "marks", e, held)
            plain = holdout_check(Path(tmp) / "marks", e, held, blend="paper", register=False)
            renders = {"marks": marks.renders["fit"], **r.renders}
            save_side_by_side(out / f"holdout_{e}.png", r.photo, renders, r.region, r.mask)
            rows.append((e, r, marks.scores["fit"], plain.scores["fit"]))
    head = (
        "fit PSNR",
        "marks",
        "matched",
        "marks",
        "tmpl PSNR",
        "fit SSIM",
        "sharp",
        "head IoU",
        "marks",
        "tmpl",
        "paper PSNR",
        "sharp",
    )
    print(f"{'expression':>13} " + " ".join(f"{h:>10}" for h in head) + f" {'pixels':>7}")
    for e, result, m, p in rows:
        f, t = result.scores["fit"], result.scores["template"]
        print(
            f"{e:>13} {f.psnr_db:10.2f} {m.psnr_db:10.2f} {f.psnr_matched_db:10.2f} "
            f"{m.psnr_matched_db:10.2f} {t.psnr_db:10.2f} {f.ssim:10.3f} "
            f"{f.sharpness:10.3f} {f.head_iou:10.3f} {m.head_iou:10.3f} {t.head_iou:10.3f} "
            f"{p.psnr_db:10.2f} {p.sharpness:10.3f} {f.pixels:7d}"
        )
    print("fit: the build (silhouettes in the fit); marks: the build without silhouettes (fitted to")
    print("marks and stereo points only); tmpl: the untouched template textured the same way; sharp: the")
    print("render's inner-face gradient energy over the photograph's; head IoU: model coverage against")
    print("the held-out photograph's person mask above the chin; paper: the marks-only fit textured with")
    print("the paper's blend, photographs as placed (before issue 13); matched: PSNR once the render's")
    print("exposure is matched to the held-out photograph's (a gain per channel over the face)")
    print(f"side-by-side pictures (photograph | marks | fit | template) in {out}/holdout_*.png")


if __name__ == "__main__":
    main()
