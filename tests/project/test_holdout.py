"""Leave one view out on real photographs: the model rendered into the held-out right camera."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from facesynth.paths import data_root
from facesynth.project import add_photos, build_project, init_project
from facesynth.project.holdout import holdout_check, save_side_by_side, score_render

pytestmark = pytest.mark.slow

SUBJECT = data_root() / "data" / "utwente-3cam" / "subject1"
ARTIFACTS = Path(__file__).resolve().parents[2] / "artifacts"
MIN_FIT_PSNR_DB = 24.0  # issue 6's target
MIN_GAIN_DB = 0.5  # over the untouched template textured the same way (measured: +1.1 dB)
# The head's outline above the chin against the held-out photograph's person mask, with the
# silhouettes in the fit (measured 0.880; 0.756 fitted to the marks alone, 0.826 template).
MIN_HEAD_IOU = 0.85


def test_fit_beats_the_template_in_a_held_out_view(tmp_path: Path) -> None:
    root = tmp_path / "p"
    init_project(root, subject="subject1")
    add_photos(root, "neutral", [SUBJECT / "neutral" / "left.jpg", SUBJECT / "neutral" / "middle.jpg"])
    report = build_project(root)
    assert report.ok, report.failed
    r = holdout_check(root, "neutral", SUBJECT / "neutral" / "right.jpg")
    ARTIFACTS.mkdir(exist_ok=True)
    save_side_by_side(ARTIFACTS / "holdout_neutral_test.png", r.photo, r.renders, r.region, r.mask)
    fit, tmpl = r.scores["fit"], r.scores["template"]
    assert fit.coverage > 0.95
    assert fit.psnr_db >= MIN_FIT_PSNR_DB, (fit, tmpl)
    assert fit.psnr_db >= tmpl.psnr_db + MIN_GAIN_DB, (fit, tmpl)
    assert fit.ssim > tmpl.ssim, (fit, tmpl)
    assert fit.head_iou >= MIN_HEAD_IOU, (fit, tmpl)
    assert fit.head_iou > tmpl.head_iou, (fit, tmpl)


def test_the_matched_psnr_forgives_exposure_only() -> None:
    """A render 20 % darker than the photograph: its PSNR suffers, the exposure-matched PSNR
    does not; a render that is wrong in its detail gains nothing from the match."""
    rng = np.random.default_rng(0)
    photo = rng.uniform(0.2, 0.8, (64, 64, 3))
    region = np.zeros((64, 64), dtype=bool)
    region[8:56, 8:56] = True
    cover = np.ones((64, 64))
    dark = score_render(0.8 * photo, cover, photo, region)
    assert dark.psnr_db < 25.0
    assert dark.psnr_matched_db > 60.0
    wrong = score_render(rng.uniform(0.2, 0.8, (64, 64, 3)), cover, photo, region)
    assert wrong.psnr_matched_db < 15.0
