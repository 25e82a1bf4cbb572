"""The build never takes a file it wrote for the user's (issue 14's third finding): a stage that
fails afterwards, or a kill right after the file is written, used to leave ``annotations.json``
matching no record, and the next builds then said "annotations by hand", kept the stale marks and
transferred the other expressions from them."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

from facesynth.annotations import load_annotations, save_annotations
from facesynth.paths import data_root
from facesynth.project import build_project
from facesynth.project import state as state_module
from facesynth.project.model import load_project
from tests.projects import photo_project

UT = data_root() / "data" / "utwente-3cam" / "subject1"


@pytest.fixture
def project(tmp_path: Path) -> Path:
    return photo_project(tmp_path / "p", subject="s")


def _lines(root: Path) -> str:
    return (root / "build.log").read_text()


def test_a_failed_stage_does_not_turn_the_builds_marks_into_the_users(project: Path) -> None:
    build_project(project, until="landmarks")
    folder = load_project(project).folder("neutral")
    # What a stage that fails does to its record (the landmarks of a replaced photograph, say).
    folder.state().forget("landmarks")
    report = build_project(project, until="landmarks")
    assert "annotations by hand" not in _lines(project)
    assert [o.status for o in report.outcomes if o.stage == "landmarks"] == ["done"]


def test_a_kill_right_after_the_marks_are_written_leaves_them_the_builds(
    project: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    real = state_module.BuildState.record

    def killed(self, stage, *args, **kwargs):  # type: ignore[no-untyped-def]
        if stage == "landmarks":
            raise KeyboardInterrupt  # as kill -9 between writing the file and recording the stage
        return real(self, stage, *args, **kwargs)

    monkeypatch.setattr(state_module.BuildState, "record", killed)
    with pytest.raises(KeyboardInterrupt):
        build_project(project, until="landmarks")
    monkeypatch.setattr(state_module.BuildState, "record", real)
    annotations = project / "expressions" / "neutral" / "annotations.json"
    assert annotations.is_file()
    report = build_project(project, until="landmarks")
    assert "annotations by hand" not in _lines(project)
    assert [o.status for o in report.outcomes if o.stage == "landmarks"] == ["done"]


def test_marks_the_user_edits_are_still_the_users(project: Path) -> None:
    build_project(project, until="landmarks")
    path = project / "expressions" / "neutral" / "annotations.json"
    ann = load_annotations(path)
    save_annotations(path, replace(ann, points=ann.points[:-1]))
    report = build_project(project, until="landmarks")
    assert "annotations by hand: neutral" in _lines(project)
    assert [o.status for o in report.outcomes if o.stage == "landmarks"] == ["kept"]
