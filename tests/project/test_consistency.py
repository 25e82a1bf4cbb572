"""The build says when a result is implausible instead of passing it off as fine (issue 14,
seventh finding: photographs of two people built with exit 0, a 10.6 px fit error and 93 % of the
skin unseen, and no word of it)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from facesynth.cli.app import main
from facesynth.paths import data_root
from facesynth.project import BuildSettings, add_photos, init_project

DATA = data_root() / "data"

pytestmark = pytest.mark.slow


# With dlib's marks the fit of two people leaves 93 % of the skin unseen (a texture warning too);
# with MediaPipe's 48 %, under the limit, and the marks reproject at 5.1 px: the focal length
# no camera has is what says it.
@pytest.mark.parametrize(
    ("model", "stages_warned"), [("dlib", ("pose", "texture")), ("mediapipe", ("pose",))]
)
def test_photographs_of_two_people_are_built_with_warnings(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], model: str, stages_warned: tuple[str, ...]
) -> None:
    root = tmp_path / "p"
    init_project(root, subject="x", settings=BuildSettings(landmark_model=model))  # type: ignore[arg-type]
    other = tmp_path / "middle.png"  # another person, named as if she were the middle camera
    shutil.copyfile(DATA / "nersemble-038" / "view1_center.png", other)
    add_photos(root, "mixed", [DATA / "utwente-3cam" / "subject1" / "neutral" / "left.jpg", other])
    assert main(["build", str(root), "--quiet"]) == 0  # built, as far as it goes ...
    err = capsys.readouterr().err
    for stage in stages_warned:  # ... and said (pose: a focal length no camera has)
        assert f"mixed: warning: {stage}:" in err
    state = json.loads((root / "expressions" / "mixed" / "build.json").read_text())
    assert state["stages"]["pose"]["warnings"]
    assert "WARNING" in (root / "build.log").read_text()
    # Up to date, the warnings are said again.
    assert main(["build", str(root), "--quiet"]) == 0
    assert "mixed: warning: pose:" in capsys.readouterr().err


def test_build_json_has_numbers(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    root = tmp_path / "p"
    init_project(root, subject="s")
    add_photos(
        root,
        "neutral",
        [DATA / "utwente-3cam" / "subject1" / "neutral" / f"{v}.jpg" for v in ("left", "middle")],
    )
    assert main(["build", str(root), "--until", "pose", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)  # stdout is the JSON document alone
    assert doc["format"] == "facesynth/build-report@1"
    pose = doc["expressions"]["neutral"]["pose"]
    assert pose["status"] == "done"
    assert 0 < pose["figures"]["rms_px"] < 5
    assert set(pose["figures"]["focal_px"]) == {"left", "middle"}
    assert pose["warnings"] == []
    state = json.loads((root / "expressions" / "neutral" / "build.json").read_text())
    assert state["stages"]["pose"]["figures"]["rms_px"] == pose["figures"]["rms_px"]
    # Up to date, the figures are the recorded ones.
    assert main(["build", str(root), "--until", "pose", "--json"]) == 0
    again = json.loads(capsys.readouterr().out)["expressions"]["neutral"]["pose"]
    assert again["status"] == "up to date"
    assert again["figures"] == pose["figures"]
