"""One face per view of a scene, with a second look where the detector first finds none."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from facesynth.errors import DetectionError, NoFaceError
from facesynth.landmarks import FaceDetection, detect_landmarks, detect_views
from facesynth.landmarks import detect as detect_module
from facesynth.landmarks.detect import RETRY_THRESHOLD


def test_a_blank_photograph_has_no_face() -> None:
    blank = np.full((300, 400, 3), 0.5, dtype=np.float32)
    with pytest.raises(NoFaceError, match=r"blank\.png: no face found"):
        detect_landmarks(blank, name="blank.png")
    with pytest.raises(NoFaceError, match=r"left\.png: no face found"):
        detect_views({"left": blank, "middle": blank}, names={"left": "left.png", "middle": "middle.png"})


def _face(width: float, score: float) -> FaceDetection:
    box = np.array([10.0, 10.0, 10.0 + width, 10.0 + width])
    return FaceDetection(box=box, score=score, points=np.zeros((68, 2)))


class FakeDetector:
    """``detect_faces`` on images told apart by their first pixel: what the detector finds at
    its default threshold and at the second look's."""

    def __init__(self, found: dict[str, list[FaceDetection]], retry: dict[str, list[FaceDetection]]) -> None:
        self.found, self.retry = found, retry
        self.calls: list[tuple[str, float]] = []

    @staticmethod
    def image(view: str) -> np.ndarray:
        return np.full((16, 16, 3), VIEWS.index(view) / 10, dtype=np.float32)

    def __call__(self, image: Any, *, threshold: float = 0.0, **_: Any) -> list[FaceDetection]:
        view = VIEWS[round(float(image[0, 0, 0]) * 10)]
        self.calls.append((view, threshold))
        return list(self.found[view] if threshold == 0.0 else self.retry[view])


VIEWS = ("left", "middle", "right", "top")


def _run(monkeypatch: pytest.MonkeyPatch, fake: FakeDetector, views: tuple[str, ...]) -> Any:
    monkeypatch.setattr(detect_module, "detect_faces", fake)
    return detect_views({v: FakeDetector.image(v) for v in views})


def test_a_missed_view_gets_a_second_look(monkeypatch: pytest.MonkeyPatch) -> None:
    """The second look takes the best-scoring face within 0.7-1.4x the median width found in
    the other views (here 105 px: 73.5-147 px)."""
    fake = FakeDetector(
        found={"left": [_face(100, 0.5)], "middle": [], "right": [_face(110, 0.3)]},
        retry={"middle": [_face(300, 0.9), _face(150, 0.8), _face(74, -0.2), _face(105, -0.5)]},
    )
    found = _run(monkeypatch, fake, ("left", "middle", "right"))
    assert list(found.faces) == ["left", "middle", "right"]
    assert found.second_look == frozenset({"middle"})
    assert found.faces["middle"].width == 74
    assert found.faces["middle"].score == -0.2
    assert ("middle", RETRY_THRESHOLD) in fake.calls


def test_later_second_looks_count_the_earlier_ones(monkeypatch: pytest.MonkeyPatch) -> None:
    """Two missed views: the second's median width (110 px) includes the first's second look."""
    fake = FakeDetector(
        found={"left": [_face(100, 0.5)], "middle": [], "right": []},
        retry={"middle": [_face(120, -0.1)], "right": [_face(150, -0.3), _face(80, -0.6)]},
    )
    found = _run(monkeypatch, fake, ("left", "middle", "right"))
    assert found.second_look == frozenset({"middle", "right"})
    assert found.faces["right"].width == 150  # 150 <= 1.4 x 110, and the better score


def test_no_face_of_the_right_size_is_still_no_face(monkeypatch: pytest.MonkeyPatch) -> None:
    fake = FakeDetector(
        found={"left": [_face(100, 0.5)], "middle": []}, retry={"middle": [_face(200, 0.9), _face(60, 0.1)]}
    )
    with pytest.raises(NoFaceError, match="no face found"):
        _run(monkeypatch, fake, ("left", "middle"))


def test_other_detection_errors_get_no_second_look(monkeypatch: pytest.MonkeyPatch) -> None:
    fake = FakeDetector(
        found={"left": [_face(100, 0.5)], "middle": [_face(100, 0.5), _face(90, 0.4)]}, retry={}
    )
    with pytest.raises(DetectionError, match="2 faces found") as error:
        _run(monkeypatch, fake, ("left", "middle"))
    assert not isinstance(error.value, NoFaceError)
    assert all(t == 0.0 for _, t in fake.calls)


def test_a_view_without_a_face_can_be_left_out(monkeypatch: pytest.MonkeyPatch) -> None:
    fake = FakeDetector(
        found={"left": [_face(100, 0.5)], "middle": [], "right": [_face(110, 0.3)]},
        retry={"middle": [_face(300, 0.9)]},  # a face, but not of the person's size
    )
    monkeypatch.setattr(detect_module, "detect_faces", fake)
    found = detect_views({v: FakeDetector.image(v) for v in ("left", "middle", "right")}, skip_faceless=True)
    assert list(found.faces) == ["left", "right"]
    assert set(found.left_out) == {"middle"}
    assert "no face found" in found.left_out["middle"]
    assert found.second_look == frozenset()
