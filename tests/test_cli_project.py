"""The project commands end to end: calibrate, init, add, build, locate, render, export."""

from __future__ import annotations

import json
import sys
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
# A held-out photograph (right, the model built from left and middle) against the model drawn
# view-dependently from its located camera, grey levels over the head: measured 0.78 (the
# view-independent texture's render 0.79); the same render 15 px to the side gives 0.64.
HELD_OUT_CORRELATION = 0.72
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
    assert main(["init", str(project), "--name", "s1"]) == 0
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
    # A two-photograph build locates by the landmarks: with its photographs moved away too
    # (their marks, re-matched from the nearest one, are then left out).
    kept = project / "photos" / "neutral"
    kept.rename(tmp_path / "moved")
    try:
        args = ["locate", str(project), "--expression", "neutral", str(SUBJECT / "neutral" / "right.jpg")]
        assert main([*args, "-o", str(tmp_path / "right_moved.json")]) == 0
    finally:
        (tmp_path / "moved").rename(kept)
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
    # The located camera with the project's photographs and cameras, no merging by hand: the
    # view-dependent render of the held-out view resembles its photograph where the head is.
    capsys.readouterr()
    assert main(["locate", str(project), "--expression", "neutral", str(SUBJECT / "neutral" / "right.jpg"),
                 "-o", str(located), "--json"]) == 0  # fmt: skip
    report = json.loads(capsys.readouterr().out)
    assert report["format"] == "facesynth/locate-report@1"
    assert report["view"] == "right"
    assert report["f_px"] == pytest.approx(cam.f, rel=1e-6)
    vd = tmp_path / "right_vd.png"
    code = main(
        ["render", "--mesh", str(folder / "mesh.obj"), "--texture", str(folder / "texture.png"),
         "--view-dependent", "--annotations", str(folder / "annotations.json"),
         "--cameras", str(folder / "cameras.json"), "--view-cameras", str(located), "--view", "right",
         "-o", str(vd)]
    )  # fmt: skip
    assert code == 0
    drawn = load_image(vd)
    photo = load_image(SUBJECT / "neutral" / "right.jpg")
    head = image.max(axis=2) > 0.05
    gray_d, gray_p = drawn.mean(axis=2)[head], photo.mean(axis=2)[head]
    assert float(np.corrcoef(gray_d, gray_p)[0, 1]) > HELD_OUT_CORRELATION
    bad = ["render", "--mesh", str(folder / "mesh.obj"), "--texture", str(folder / "texture.png"),
           "--view-cameras", str(located), "--view", "left", "-o", str(vd)]  # fmt: skip
    assert main(bad) == 1
    assert "--view-cameras" in capsys.readouterr().err

    glb = tmp_path / "s1.glb"
    capsys.readouterr()
    assert main(["export", str(project), "-o", str(glb), "--obj-dir", str(tmp_path / "obj"), "--json"]) == 0
    exported = json.loads(capsys.readouterr().out)
    assert exported["format"] == "facesynth/export-report@1"
    assert exported["bytes"] == glb.stat().st_size
    assert exported["obj_units"] == "m"
    assert str(tmp_path / "obj" / "neutral" / "mesh.obj") in exported["files"]
    assert glb.read_bytes()[:4] == b"glTF"
    assert (tmp_path / "obj" / "neutral" / "mesh.obj").is_file()
    assert "mtllib mesh.mtl" in (tmp_path / "obj" / "neutral" / "mesh.obj").read_text()[:400]
    assert (tmp_path / "obj" / "neutral" / "texture.png").is_file()
    # In metres by default (Blender, game engines): the head 0.2-0.4 m tall from the chin to the
    # crown (0.24 here; the whole mesh, neck and shoulders too, 0.39-0.41) and the outer eye
    # corners 7-13 cm apart, as people's are; in cm when asked.
    from facesynth.template import load_template

    metres = read_obj_vertices(tmp_path / "obj" / "neutral" / "mesh.obj")
    chin = metres[load_template().landmarks68[8]]
    assert 0.2 <= float(metres[:, 1].max() - chin[1]) <= 0.4
    from facesynth.expression.io import load_subject

    aligned = load_subject(project / "subject").expressions["neutral"].vertices
    np.testing.assert_allclose(metres, aligned / 100, atol=1e-6)  # the subject's, as the GLB's
    corners = metres[load_template().landmarks68[[36, 45]]]
    assert 0.07 <= float(np.linalg.norm(corners[0] - corners[1])) <= 0.13
    # render reads the unit the exported OBJ says: drawn as the build's centimetre mesh is.
    in_metres = tmp_path / "right_m.png"
    code = main(
        ["render", "--mesh", str(tmp_path / "obj" / "neutral" / "mesh.obj"),
         "--texture", str(tmp_path / "obj" / "neutral" / "texture.png"),
         "--cameras", str(located), "--view", "right", "-o", str(in_metres)]
    )  # fmt: skip
    assert code == 0
    drawn_m = load_image(in_metres)
    assert float(np.mean(np.abs(drawn_m - image) > 0.1)) < 0.01, "the metre OBJ drawn at another size"
    assert "units: metres" in (tmp_path / "obj" / "neutral" / "mesh.obj").read_text()[:400]
    assert (
        main(["export", str(project), "-o", str(glb), "--obj-dir", str(tmp_path / "cm"), "--units", "cm"])
        == 0
    )
    np.testing.assert_allclose(
        read_obj_vertices(tmp_path / "cm" / "neutral" / "mesh.obj"), 100 * metres, atol=1e-3
    )
    # OpenUSD by the name: one package with its textures, readable by pxr.
    from pxr import Usd, UsdGeom

    usdz = tmp_path / "s1.usdz"
    capsys.readouterr()
    assert main(["export", str(project), "-o", str(usdz), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["bytes"] == usdz.stat().st_size
    assert report["variants"] == ["neutral"]
    stage = Usd.Stage.Open(str(usdz))
    points = UsdGeom.Mesh(stage.GetPrimAtPath("/Head/Mesh")).GetPointsAttr().Get()
    assert len(points) == report["points"]
    assert 0.2 <= float(np.ptp(np.asarray(points)[:, 1])) <= 0.5  # metres (not centimetres)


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


def test_init_chooses_the_landmark_model(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    project = tmp_path / "p"
    assert main(["init", str(project), "--landmark-model", "mediapipe"]) == 0
    assert "landmarks mediapipe" in capsys.readouterr().out
    doc = json.loads((project / "project.json").read_text())
    assert doc["settings"]["landmark_model"] == "mediapipe"
    with pytest.raises(SystemExit):
        main(["init", str(tmp_path / "q"), "--landmark-model", "openface"])
    # The default, auto, is settled when the project is made: it keeps the model it got.
    from facesynth.landmarks import resolve_landmark_model

    assert main(["init", str(tmp_path / "r")]) == 0
    doc = json.loads((tmp_path / "r" / "project.json").read_text())
    # (the set-up installs MediaPipe where its wheels exist: Python 3.11 and 3.12)
    expected = "mediapipe" if sys.version_info < (3, 13) else "dlib"
    assert doc["settings"]["landmark_model"] == resolve_landmark_model("auto") == expected
