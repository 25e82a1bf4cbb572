"""``facesynth rig``: the person's rig from a project's subject, into its rig folder."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from facesynth.cli import main
from facesynth.errors import ProjectError
from facesynth.expression import synthetic_subject
from facesynth.expression.io import save_subject
from facesynth.project import init_project
from facesynth.project.rig import rig_project
from facesynth.rig import load_rig
from facesynth.template import Template


@pytest.fixture
def project(tmp_path: Path, template: Template) -> Path:
    root = tmp_path / "p"
    init_project(root, subject="s")
    save_subject(root / "subject", synthetic_subject(4, template=template), template)
    return root


def test_the_command_writes_a_rig_that_reproduces_the_captured_expressions(
    project: Path, template: Template, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["rig", str(project), "--assign", "tongueOut=happy", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["format"] == "facesynth/rig-report@1"
    assert doc["shapes"] == 54
    assert doc["assigned"] == {"tongueOut": "happy"}
    for name, before in doc["error_before_mm"].items():
        assert doc["error_after_mm"][name] <= before, name
    rig = load_rig(project / "rig")
    assert "tongueOut" in rig.names
    saved = json.loads((project / "rig" / "rig.json").read_text())
    assert saved["arkit"]["eyeBlink_L"] == "eyeBlinkLeft"
    assert saved["arkit"]["tongueOut"] == "tongueOut"
    # The surprised expression's weights reproduce its face from the saved rig (within 0.1 mm).
    face = template.region("narrow_face")
    want = synthetic_subject(4, template=template).expressions["surprised"].vertices
    got = rig.blend(rig.captured["surprised"])
    assert np.linalg.norm((got - want)[face], axis=1).mean() < 0.01


def test_without_a_subject_or_with_a_bad_assignment_it_says_so(project: Path, tmp_path: Path) -> None:
    bare = tmp_path / "bare"
    init_project(bare, subject="b")
    with pytest.raises(ProjectError, match="no subject built yet"):
        rig_project(bare)
    assert main(["rig", str(project), "--assign", "tongueOut"]) == 1
    assert main(["rig", str(project), "--assign", "jawOpen=happy"]) == 1
    assert main(["rig", str(project), "--assign", "tongueOut=nope"]) == 1


def test_the_export_carries_the_rig_unless_told_not_to(
    project: Path, tmp_path: Path, template: Template, capsys: pytest.CaptureFixture[str]
) -> None:
    from facesynth.rig import ARKIT_NAMES

    assert main(["rig", str(project), "--json"]) == 0
    capsys.readouterr()
    assert main(["export", str(project), "-o", str(tmp_path / "a.glb"), "--json"]) == 0
    targets = json.loads(capsys.readouterr().out)["morph_targets"]
    assert targets[-52:] == list(ARKIT_NAMES)
    assert main(["export", str(project), "-o", str(tmp_path / "b.glb"), "--no-rig", "--json"]) == 0
    assert not set(ARKIT_NAMES) & set(json.loads(capsys.readouterr().out)["morph_targets"])
    # A rig made from an earlier neutral is not silently exported with the new one.
    subject = synthetic_subject(5, template=template)
    save_subject(project / "subject", subject, template)
    assert main(["export", str(project), "-o", str(tmp_path / "c.glb")]) == 1
    assert "earlier build of the neutral" in capsys.readouterr().err
