"""The project commands end to end: calibrate, init, add, build, locate, render, export."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from facesynth.camera_file import load_cameras
from facesynth.cli import main
from facesynth.images import load_image
from facesynth.lens import load_calibration
from facesynth.meshio import read_obj_vertices
from facesynth.paths import data_root

UT = data_root() / "data" / "utwente-3cam"
SUBJECT = UT / "subject1"


def test_calibrate_writes_a_rig(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "calibration.json"
    code = main(
        ["calibrate", *(str(UT / "calibration1" / c) for c in ("middle", "left", "right")), "-o", str(out)]
    )
    assert code == 0
    text = capsys.readouterr().out
    assert "9 x 6 inner corners" in text
    calib = load_calibration(out)
    assert set(calib.cameras) == {"middle", "left", "right"}
    assert main(["calibrate", str(tmp_path), "-o", str(out)]) == 1  # a folder with no images


@pytest.mark.slow
def test_build_locate_render_export(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    project = tmp_path / "p"
    assert main(["init", str(project), "--subject", "s1"]) == 0
    photos = [str(SUBJECT / "neutral" / f"{v}.jpg") for v in ("left", "middle")]
    assert main(["add", str(project), "--expression", "neutral", *photos, "--azimuth", "left=-20"]) == 0
    assert (
        json.loads((project / "project.json").read_text())["expressions"]["neutral"]["photos"]["left"][
            "azimuth_deg"
        ]
        == -20
    )
    assert main(["build", str(project), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "neutral/texture:" in out
    assert "subject.json" in out
    # Running it again redoes nothing.
    assert main(["build", str(project), "--quiet"]) == 0
    assert out.count("up to date") == 0
    assert capsys.readouterr().out.count("up to date") == 4

    located = tmp_path / "right.json"
    assert (
        main(
            [
                "locate",
                str(project),
                "--expression",
                "neutral",
                str(SUBJECT / "neutral" / "right.jpg"),
                "-o",
                str(located),
            ]
        )
        == 0
    )
    cam = load_cameras(located).cameras["right"]
    assert cam.width == 1024
    render = tmp_path / "right.png"
    folder = project / "expressions" / "neutral"
    code = main(
        ["render", "--mesh", str(folder / "mesh.obj"), "--texture", str(folder / "texture.png"),
         "--cameras", str(located), "--view", "right", "-o", str(render)]
    )  # fmt: skip
    assert code == 0
    image = load_image(render)
    assert image.shape == (1024, 1024, 3)
    assert float(np.mean(image.max(axis=2) > 0.05)) > 0.2  # the head covers a good part of it

    glb = tmp_path / "s1.glb"
    assert main(["export", str(project), "-o", str(glb), "--obj-dir", str(tmp_path / "obj")]) == 0
    assert glb.read_bytes()[:4] == b"glTF"
    assert (tmp_path / "obj" / "neutral" / "mesh.obj").is_file()
    assert "mtllib mesh.mtl" in (tmp_path / "obj" / "neutral" / "mesh.obj").read_text()[:400]
    assert (tmp_path / "obj" / "neutral" / "texture.png").is_file()
    # In metres by default (Blender, game engines): a head 0.2-0.4 m tall; in cm when asked.
    metres = read_obj_vertices(tmp_path / "obj" / "neutral" / "mesh.obj")
    assert 0.2 <= float(np.ptp(metres[:, 1])) <= 0.4
    assert "units: metres" in (tmp_path / "obj" / "neutral" / "mesh.obj").read_text()[:400]
    assert (
        main(["export", str(project), "-o", str(glb), "--obj-dir", str(tmp_path / "cm"), "--units", "cm"])
        == 0
    )
    np.testing.assert_allclose(
        read_obj_vertices(tmp_path / "cm" / "neutral" / "mesh.obj"), 100 * metres, atol=1e-3
    )


def test_project_errors_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    project = tmp_path / "p"
    assert main(["init", str(project)]) == 0
    bad = tmp_path / "left.jpg"
    bad.write_bytes(b"not a jpeg")
    assert main(["add", str(project), "--expression", "neutral", str(bad)]) == 1
    assert "not a readable image" in capsys.readouterr().err
    assert main(["build", str(project)]) == 1
    assert "no expressions yet" in capsys.readouterr().err
    assert (
        main(["locate", str(project), "--expression", "neutral", str(bad), "-o", str(tmp_path / "x.json")])
        == 1
    )
    assert (
        main(
            [
                "add",
                str(project),
                "--expression",
                "neutral",
                str(SUBJECT / "neutral" / "left.jpg"),
                "--azimuth",
                "left:20",
            ]
        )
        == 1
    )
    assert "VIEW=DEGREES" in capsys.readouterr().err


def test_init_takes_the_session_camera_model(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["init", str(tmp_path / "rig"), "--camera-model", "fixed-rig"]) == 0
    assert "cameras fixed-rig" in capsys.readouterr().out
    doc = json.loads((tmp_path / "rig" / "project.json").read_text())
    assert doc["settings"]["camera_model"] == "fixed-rig"
    with pytest.raises(SystemExit):
        main(["init", str(tmp_path / "bad"), "--camera-model", "tripod"])
    assert not (tmp_path / "bad").exists()
