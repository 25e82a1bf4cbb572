"""Annotation transfer (§5) on real photographs: neutral marks carried to the smile."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from facesynth.annotations import ImageInfo
from facesynth.errors import InputError
from facesynth.images import load_image
from facesynth.landmarks import detect_landmarks, landmark_annotations, to_gray, transfer_annotations
from facesynth.paths import data_root
from facesynth.template import Template

SUBJECT = data_root() / "data" / "utwente-3cam" / "subject1"
VIEWS = ("left", "middle")
# Rigid features (eye corners, nose) barely move between neutral and smile; after transfer they
# should lie within this distance of where the detector puts them in the smile photographs.
RIGID_IBUG = (27, 28, 29, 30, 36, 39, 42, 45)
MAX_RIGID_DISAGREEMENT_PX = 4.0


@pytest.fixture(scope="module")
def photos() -> dict[str, dict[str, np.ndarray]]:
    return {e: {v: load_image(SUBJECT / e / f"{v}.jpg") for v in VIEWS} for e in ("neutral", "smile")}


def _annotations(template: Template, images: dict[str, np.ndarray], expression: str):  # type: ignore[no-untyped-def]
    infos = {v: ImageInfo(name=v, width=1024, height=1024) for v in VIEWS}
    pts = {v: detect_landmarks(img).points for v, img in images.items()}
    return landmark_annotations(expression, infos, pts, template, reference="middle"), pts


def test_transfer_follows_the_face_with_confidence(template: Template, photos: dict) -> None:
    source, _ = _annotations(template, photos["neutral"], "neutral")
    _, smile_pts = _annotations(template, photos["smile"], "smile")
    grays = {e: {v: to_gray(i) for v, i in photos[e].items()} for e in photos}
    result = transfer_annotations(source, grays["neutral"], grays["smile"], expression="smile")
    assert result.annotations.expression == "smile"
    conf = np.array([m.confidence for m in result.marks])
    assert np.median(conf) > 0.8
    by_label = {p.label: p for p in result.annotations.points}
    errs = [
        np.linalg.norm(by_label[f"ibug{i}"].at[v] - smile_pts[v][i])
        for i in RIGID_IBUG
        for v in VIEWS
        if f"ibug{i}" in by_label and v in by_label[f"ibug{i}"].at
    ]
    assert len(errs) >= 12
    assert np.median(errs) < MAX_RIGID_DISAGREEMENT_PX
    # Every flagged mark is left out of the transferred annotations.
    for m in result.flagged:
        if m.kind == "point":
            label = source.points[m.index].label
            assert label not in by_label or m.image not in by_label[label].at


def test_a_deliberately_wrong_guess_gets_low_confidence(template: Template, photos: dict) -> None:
    source, _ = _annotations(template, photos["neutral"], "neutral")
    grays = {e: {v: to_gray(i) for v, i in photos[e].items()} for e in photos}
    # Shift the old marks 60 px down in the old photograph: the patches searched for are then of
    # other places than the marks claim, and nothing near the old position looks like them.
    wrong = replace(
        source,
        points=tuple(
            replace(p, at={v: xy + np.array([0.0, 60.0]) for v, xy in p.at.items()}) for p in source.points
        ),
    )
    shifted_grays = {v: np.roll(g, 150, axis=1) for v, g in grays["smile"].items()}
    good = transfer_annotations(source, grays["neutral"], grays["smile"], expression="smile")
    bad = transfer_annotations(wrong, grays["neutral"], shifted_grays, expression="smile")
    good_conf = np.median([m.confidence for m in good.marks])
    bad_conf = np.median([m.confidence for m in bad.marks])
    assert bad_conf < 0.5 < good_conf
    assert len(bad.flagged) > 0.8 * len(bad.marks)
    assert len(bad.annotations.points) < len(good.annotations.points)


def test_transfer_needs_the_same_views(template: Template, photos: dict) -> None:
    source, _ = _annotations(template, photos["neutral"], "neutral")
    g = {v: to_gray(i) for v, i in photos["neutral"].items()}
    with pytest.raises(InputError, match="no photograph for view"):
        transfer_annotations(source, g, {"left": g["left"]}, expression="smile")


def test_the_transfer_window_scales_with_the_photographs() -> None:
    from facesynth.landmarks import transfer_window

    # The numbers the build's transfer stage always used: 1/85 and 1/40 of the longest side.
    for side in (64, 300, 510, 512, 1024, 1700, 3000, 4032):
        assert transfer_window(side) == (max(6, round(side / 85)), max(8, round(side / 40)))
    assert transfer_window(1024) == (12, 26)
    assert transfer_window(320) == (6, 8)  # small photographs keep a usable patch
