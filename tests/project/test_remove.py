"""``facesynth remove``: an expression or one photograph of it leaves the project (issue 14,
seventh finding: no command removed either)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from facesynth.cli.app import main
from facesynth.errors import ProjectError
from facesynth.paths import data_root
from facesynth.project import add_photos, build_project, init_project, remove_expression, remove_view
from facesynth.project.model import load_project

UT = data_root() / "data" / "utwente-3cam" / "subject1"


@pytest.fixture
def project(tmp_path: Path) -> Path:
    root = tmp_path / "p"
    init_project(root, subject="s")
    add_photos(root, "neutral", [UT / "neutral" / v for v in ("left.jpg", "middle.jpg", "right.jpg")])
    add_photos(root, "smile", [UT / "smile" / v for v in ("left.jpg", "middle.jpg")])
    return root


def test_an_expression_goes_with_its_photographs_and_built_files(project: Path) -> None:
    build_project(project, only=["smile"], until="landmarks")
    assert (project / "expressions" / "smile" / "annotations.json").is_file()
    remove_expression(project, "smile")
    assert list(load_project(project).expressions) == ["neutral"]
    assert not (project / "photos" / "smile").exists()
    assert not (project / "expressions" / "smile").exists()
    assert (project / "photos" / "neutral" / "left.jpg").is_file()


def test_a_view_goes_and_the_stages_that_used_it_run_again(project: Path) -> None:
    build_project(project, only=["neutral"], until="landmarks")
    remove_view(project, "neutral", "right")
    assert list(load_project(project).expressions["neutral"].photos) == ["left", "middle"]
    assert not (project / "photos" / "neutral" / "right.jpg").exists()
    report = build_project(project, only=["neutral"], until="landmarks")
    assert [o.status for o in report.outcomes if o.stage == "landmarks"] == ["done"]
    ann = json.loads((project / "expressions" / "neutral" / "annotations.json").read_text())
    assert set(ann["images"]) == {"left", "middle"}


def test_unknown_names_change_nothing(project: Path) -> None:
    before = (project / "project.json").read_bytes()
    with pytest.raises(ProjectError, match="no view 'top'"):
        remove_view(project, "neutral", "top")
    with pytest.raises(ProjectError):
        remove_expression(project, "frown")
    with pytest.raises(ProjectError):
        remove_expression(project, "../photos")
    assert (project / "project.json").read_bytes() == before


def test_the_command(project: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["remove", str(project), "--expression", "neutral", "--view", "middle"]) == 0
    assert "views left: left, right" in capsys.readouterr().out
    assert main(["remove", str(project), "--expression", "smile"]) == 0
    assert list(load_project(project).expressions) == ["neutral"]
    assert main(["remove", str(project), "--expression", "smile"]) == 1
