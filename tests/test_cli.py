import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from facesynth.camera_file import load_cameras
from facesynth.cli import main
from facesynth.synth import make_scene, write_scene


@pytest.fixture
def scene_dir(tmp_path: Path) -> Path:
    write_scene(make_scene(5, landmarks="ibug68", sigma_px=0.5), tmp_path)
    return tmp_path


@pytest.mark.parametrize("method", ["paper", "lm"])
@pytest.mark.parametrize("focal", ["per-camera", "shared"])
def test_pose_writes_cameras_and_prints_a_line_per_camera(
    scene_dir: Path, capsys: pytest.CaptureFixture[str], method: str, focal: str
) -> None:
    out = scene_dir / "cameras.json"
    code = main(
        [
            "pose",
            str(scene_dir / "annotations.json"),
            "-o",
            str(out),
            "--method",
            method,
            "--focal-mode",
            focal,
        ]
    )
    assert code == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 6
    assert all(line.strip().startswith(f"view{k}") for k, line in enumerate(lines[:5]))
    assert lines[-1].startswith("RMS reprojection error")
    cams = load_cameras(out)
    assert set(cams.cameras) == {f"view{k}" for k in range(5)}
    assert len(cams.points) == 68
    assert cams.rms_px is not None
    # The scene's cameras have different lenses: one shared focal length cannot fit them exactly.
    assert cams.rms_px < (1.0 if focal == "per-camera" else 10.0)
    assert cams.extra["method"] == method
    assert cams.extra["focal_mode"] == focal


def test_pose_with_known_focal_lengths_from_a_file(scene_dir: Path) -> None:
    out = scene_dir / "cameras.json"
    code = main(
        [
            "pose",
            str(scene_dir / "annotations.json"),
            "-o",
            str(out),
            "--focal-mode",
            "fixed",
            "--intrinsics",
            str(scene_dir / "truth.json"),
        ]
    )
    assert code == 0
    found, truth = load_cameras(out), load_cameras(scene_dir / "truth.json")
    for name, cam in found.cameras.items():
        assert cam.f == pytest.approx(truth.cameras[name].f)


def test_pose_photos_uses_the_photo_solver(scene_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from facesynth.annotations import load_annotations
    from facesynth.pose import PhotoPoseOptions, recover_photo_pose

    out = scene_dir / "cameras.json"
    assert main(["pose", str(scene_dir / "annotations.json"), "-o", str(out), "--photos"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 6
    assert "(photos, focal per-camera, start: " in lines[-1]
    assert "outlier mark(s) dropped" in lines[-1]
    # What `facesynth build` would find from these marks (no EXIF: the photographs are not there).
    solved = recover_photo_pose(load_annotations(scene_dir / "annotations.json"), None, PhotoPoseOptions())
    cams = load_cameras(out)
    assert cams.rms_px == pytest.approx(solved.pose.rms_px, rel=1e-12)
    for name, cam in solved.pose.cameras.items():
        assert np.allclose(cams.cameras[name].R, cam.R, rtol=0, atol=1e-12)
        assert cams.cameras[name].f == pytest.approx(cam.f, rel=1e-12)
    # As the build writes them: with each solved focal length's spread.
    assert cams.extra["focal_std_px"] == pytest.approx(solved.focal_std_px, rel=1e-9)
    # Its own robust loss: the plain solver's options are refused, not silently ignored.
    args = ["pose", str(scene_dir / "annotations.json"), "-o", str(out), "--photos", "--loss", "huber"]
    assert main(args) == 1
    assert "--photos: --loss do not apply" in capsys.readouterr().err


def test_pose_photos_holds_known_focal_lengths_fixed(
    scene_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = scene_dir / "cameras.json"
    args = ["pose", str(scene_dir / "annotations.json"), "-o", str(out), "--photos"]
    assert main([*args, "--intrinsics", str(scene_dir / "truth.json")]) == 0
    # As `facesynth build` with a calibration: fixed, whatever --focal says.
    assert "(photos, focal fixed, start: " in capsys.readouterr().out.strip().splitlines()[-1]
    found, truth = load_cameras(out), load_cameras(scene_dir / "truth.json")
    for name, cam in found.cameras.items():
        assert cam.f == pytest.approx(truth.cameras[name].f, rel=1e-12)
    assert found.extra["focal_mode"] == "fixed"
    assert "focal_std_px" not in found.extra


def test_bad_input_gives_a_one_line_error_and_non_zero_exit(tmp_path: Path, scene_dir: Path) -> None:
    doc = json.loads((scene_dir / "annotations.json").read_text())
    doc["points"][0]["at"]["view0"] = [5000.0, 1.0]
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    proc = subprocess.run(
        [sys.executable, "-m", "facesynth", "pose", str(bad), "-o", str(tmp_path / "c.json")],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 1
    assert proc.stdout == ""
    err = proc.stderr.strip().splitlines()
    assert len(err) == 1
    assert "outside image 'view0'" in err[0]
    assert not (tmp_path / "c.json").exists()


def test_a_failed_solve_exits_2_and_keeps_the_old_output(tmp_path: Path, scene_dir: Path) -> None:
    doc = json.loads((scene_dir / "annotations.json").read_text())
    doc["images"]["view2"]["azimuth_deg"] += 180
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    out = tmp_path / "c.json"
    out.write_text("previous")
    assert main(["pose", str(bad), "-o", str(out)]) == 2
    assert out.read_text() == "previous"


def test_synth_and_demo(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["synth", "-o", str(tmp_path / "s"), "--views", "3", "--points", "dense112"]) == 0
    assert (tmp_path / "s" / "annotations.json").is_file()
    capsys.readouterr()
    assert main(["demo", "-o", str(tmp_path / "d")]) == 0
    text = capsys.readouterr().out
    assert (tmp_path / "d" / "blend_worried.png").is_file()
    assert "paper's method (§2.1)" in text
    assert "bundle adjustment" in text
    assert text.count("view") >= 10
    assert np.isfinite(load_cameras(tmp_path / "d" / "truth.json").rms_px or 0.0)


def test_fit_writes_the_template_topology_and_reports_stages(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from facesynth.meshio import read_obj
    from facesynth.template import load_template

    write_scene(make_scene(6, landmarks="pose13", refine="dense112", sigma_px=0.5), tmp_path)
    assert main(["pose", str(tmp_path / "annotations.json"), "-o", str(tmp_path / "c.json")]) == 0
    capsys.readouterr()
    mesh = tmp_path / "mesh.obj"
    code = main(
        [
            "fit",
            str(tmp_path / "annotations.json"),
            "--cameras",
            str(tmp_path / "c.json"),
            "-o",
            str(mesh),
            "--report",
        ]
    )
    assert code == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert [line.split(":")[0].strip() for line in lines[:3]] == ["template", "pose points", "refinement 1"]
    template = load_template()
    written = read_obj(mesh)
    assert written.vertices.shape == template.vertices.shape
    np.testing.assert_array_equal(written.faces, template.faces)
    np.testing.assert_array_equal(written.face_uvs, template.face_uvs)
    np.testing.assert_allclose(written.uvs, template.uvs, atol=1e-6)
    assert written.materials == template.materials
    assert np.abs(written.vertices - template.vertices).max() > 0.1
    with_prior = tmp_path / "prior.obj"
    args = ["fit", str(tmp_path / "annotations.json"), "--cameras", str(tmp_path / "c.json")]
    assert (
        main([*args, "-o", str(with_prior), "--prior", "identity+expression", "--kernel", "thin_plate"]) == 0
    )
    assert read_obj(with_prior).vertices.shape == template.vertices.shape
    assert main([*args, "-o", str(with_prior), "--refinements", "-1"]) == 1  # a one-line error
    # A failure with --json still gives a document on stdout (and the line on stderr).
    capsys.readouterr()
    assert main([*args, "-o", str(tmp_path / "j.obj"), "--json", "--refinements", "-1"]) == 1
    out = capsys.readouterr()
    assert json.loads(out.out) == {
        "format": "facesynth/error@1",
        "command": "fit",
        "error": out.err.split("error: ", 1)[1].strip(),
    }
    # --json: one document with the stages the lines give, nothing else on stdout.
    capsys.readouterr()
    assert main([*args, "-o", str(tmp_path / "j.obj"), "--json", "--units", "m"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["format"] == "facesynth/fit-report@1"
    assert [s["name"] for s in doc["stages"]] == ["template", "pose points", "refinement 1"]
    assert doc["stages"][-1]["reprojection_rms_px"] < doc["stages"][0]["reprojection_rms_px"]
    assert doc["units"] == "m"
    assert doc["vertices"] == template.n_vertices
    assert doc["constraints"] > 13


def test_fit_with_stereo_points_is_the_builds_fit(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """`facesynth fit --stereo-points N` gives the mesh the build's fit stage computes (§2.3)."""
    from dataclasses import replace

    from facesynth.annotations import load_annotations, save_annotations
    from facesynth.camera_file import save_cameras
    from facesynth.fit import (
        StereoRefineOptions,
        fit_annotations,
        refine_with_stereo,
        seat_inner_parts,
    )
    from facesynth.images import save_image
    from facesynth.landmarks import load_grays
    from facesynth.meshio import read_obj_vertices, write_obj
    from facesynth.template import load_template
    from tests.fit.helpers import photographed_scene

    template = load_template()
    shot = photographed_scene(template)
    cams = shot.cameras
    images = {}
    for view, image in shot.images.items():
        save_image(tmp_path / f"{view}.png", image)
        images[view] = replace(shot.annotations.images[view], path=f"{view}.png")
    save_annotations(tmp_path / "annotations.json", replace(shot.annotations, images=images))
    save_cameras(tmp_path / "c.json", cams)
    out = tmp_path / "mesh.obj"
    args = ["fit", str(tmp_path / "annotations.json"), "--cameras", str(tmp_path / "c.json"), "-o", str(out)]
    settings = ["--prior", "identity", "--smoothing", "0.01", "--stereo-points", "600"]
    assert main([*args, *settings]) == 0
    # What Builder.fit calls, in the same way.
    ann = load_annotations(tmp_path / "annotations.json")
    cameras = load_cameras(tmp_path / "c.json")
    first = fit_annotations(ann, cameras, template, smoothing=0.01, prior=("identity",), refinements=2)
    options = StereoRefineOptions(points=600, smoothing=0.01, prior=("identity",))
    stereo = refine_with_stereo(ann, cameras, template, load_grays(ann), first, options)
    assert stereo.stereo_points > 20
    assert f"({stereo.stereo_points} from stereo between the photographs" in capsys.readouterr().out
    # Then, as the build does, the teeth and the mouth's inside behind the lips and the lids
    # over the eyeballs.
    seated = seat_inner_parts(template, stereo.fit.vertices).vertices
    write_obj(tmp_path / "direct.obj", template, seated, comment="direct")
    np.testing.assert_array_equal(read_obj_vertices(out), read_obj_vertices(tmp_path / "direct.obj"))
    assert main([*args, "--stereo-points", "-1"]) == 1  # a one-line error
    assert main([*args, "--stereo-points", "300", "--kernel", "thin_plate"]) == 1


def test_build_stops_after_any_stage_of_the_build_and_defaults_to_the_last() -> None:
    from facesynth.cli import build_parser
    from facesynth.project import STAGES

    parser = build_parser()
    assert parser.parse_args(["build", "p"]).until == STAGES[-1] == "texture"
    for stage in STAGES:
        assert parser.parse_args(["build", "p", "--until", stage]).until == stage
    with pytest.raises(SystemExit):
        parser.parse_args(["build", "p", "--until", "export"])


def test_every_option_of_every_command_says_what_it_is() -> None:
    import argparse

    from facesynth.cli.app import build_parser

    parser = build_parser()
    commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    silent = [
        (name, action.option_strings or [action.dest])
        for name, command in commands.choices.items()
        for action in command._actions
        if not isinstance(action, argparse._HelpAction) and not action.help
    ]
    assert silent == []


def test_version(capsys) -> None:
    from facesynth.cli.app import main

    with pytest.raises(SystemExit) as done:
        main(["--version"])
    assert done.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("facesynth ")
    assert out.strip().split()[1][0].isdigit()


@pytest.mark.parametrize("photos", [False, True])
def test_pose_json_is_one_document_with_the_cameras_written(
    scene_dir: Path, capsys: pytest.CaptureFixture[str], photos: bool
) -> None:
    import json

    out = scene_dir / "cameras.json"
    args = ["pose", str(scene_dir / "annotations.json"), "-o", str(out), "--json"] + (
        ["--photos"] if photos else []
    )
    assert main(args) == 0
    doc = json.loads(capsys.readouterr().out)  # stdout is the document alone
    assert doc["format"] == "facesynth/pose-report@1"
    assert doc["solver"] == ("photos" if photos else "lm")
    cams = load_cameras(out)
    assert set(doc["cameras"]) == set(cams.cameras) == {f"view{k}" for k in range(5)}
    assert doc["rms_px"] == pytest.approx(cams.rms_px, abs=1e-4)
    for name, cam in cams.cameras.items():
        assert doc["cameras"][name]["f_px"] == pytest.approx(cam.f, abs=1e-3)
    if photos:
        assert "outliers_dropped" in doc
