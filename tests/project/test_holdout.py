"""Leave one view out on real photographs: the model rendered into the held-out right camera."""

from __future__ import annotations

from pathlib import Path

import pytest

from facesynth.paths import data_root
from facesynth.project import add_photos, build_project, init_project
from facesynth.project.holdout import holdout_check, save_side_by_side

pytestmark = pytest.mark.slow

SUBJECT = data_root() / "data" / "utwente-3cam" / "subject1"
ARTIFACTS = Path(__file__).resolve().parents[2] / "artifacts"
MIN_FIT_PSNR_DB = 24.0  # issue 6's target
MIN_GAIN_DB = 0.5  # over the untouched template textured the same way (measured: +1.1 dB)


def test_fit_beats_the_template_in_a_held_out_view(tmp_path: Path) -> None:
    root = tmp_path / "p"
    init_project(root, subject="subject1")
    add_photos(root, "neutral", [SUBJECT / "neutral" / "left.jpg", SUBJECT / "neutral" / "middle.jpg"])
    report = build_project(root)
    assert report.ok, report.failed
    r = holdout_check(root, "neutral", SUBJECT / "neutral" / "right.jpg")
    ARTIFACTS.mkdir(exist_ok=True)
    save_side_by_side(ARTIFACTS / "holdout_neutral_test.png", r.photo, r.renders, r.region)
    fit, tmpl = r.scores["fit"], r.scores["template"]
    assert fit.coverage > 0.95
    assert fit.psnr_db >= MIN_FIT_PSNR_DB, (fit, tmpl)
    assert fit.psnr_db >= tmpl.psnr_db + MIN_GAIN_DB, (fit, tmpl)
    assert fit.ssim > tmpl.ssim, (fit, tmpl)
