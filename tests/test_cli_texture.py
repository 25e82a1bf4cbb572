"""`facesynth texture` and `facesynth render` end to end on photographs of the LPS scan."""

import json
from pathlib import Path

import numpy as np
import pytest

from facesynth.camera_file import CameraSet, save_cameras
from facesynth.cli import main
from facesynth.images import load_image, save_image
from facesynth.paths import data_root
from facesynth.synth.scan import lps_camera, lps_scene
from facesynth.texture.metrics import psnr

pytestmark = pytest.mark.slow

VIEWS = ((-40.0, 5.0), (0.0, 5.0), (40.0, 5.0))
SELECT_SLACK_DB = 0.3
# The selection texture differs from the paper's somewhere by at least this (colours in [0, 1];
# measured 0.071: with the true shape the two agree nearly everywhere).
MIN_TEXTURE_DIFFERENCE = 0.03


@pytest.fixture(scope="module")
def photo_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("lps")
    scene = lps_scene(VIEWS, size=512)
    images = {}
    for photo in scene.photos:
        save_image(folder / f"{photo.name}.png", photo.image)
        images[photo.name] = {"path": f"{photo.name}.png", "width": 512, "height": 512}
    doc = {"format": "facesynth/annotations@1", "expression": "neutral", "images": images, "points": []}
    (folder / "photos.json").write_text(json.dumps(doc))
    cams = {p.name: p.camera for p in scene.photos}
    cams["novel"] = lps_camera(20.0, 0.0, 256)  # a camera with no photograph, another size
    save_cameras(folder / "cameras.json", CameraSet(cameras=cams))
    return folder


def test_texture_then_render_a_camera_without_photograph(
    photo_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    mesh = str(data_root() / "data" / "lps-head" / "head.obj")
    common = ["--cameras", str(photo_dir / "cameras.json"), "--mesh", mesh, "--mesh-scale", "100"]
    tex = photo_dir / "tex.png"
    assert (
        main(
            [
                "texture",
                "--annotations",
                str(photo_dir / "photos.json"),
                *common,
                "-o",
                str(tex),
                "--texture-size",
                "1024",
            ]
        )
        == 0
    )
    assert "unseen" in capsys.readouterr().out
    assert load_image(tex).shape == (1024, 1024, 3)
    assert load_image(photo_dir / "tex_seen.png").shape == (1024, 1024, 3)
    out = photo_dir / "novel.png"
    args = [
        "render",
        "--mesh",
        mesh,
        "--mesh-scale",
        "100",
        "--texture",
        str(tex),
        "--cameras",
        str(photo_dir / "cameras.json"),
    ]
    assert main([*args, "--view", "novel", "-o", str(out)]) == 0
    novel = load_image(out)
    assert novel.shape == (256, 256, 3)  # the camera's own size
    # Against the truth rendered from the scan's own texture.
    from facesynth.render import render_textured
    from facesynth.synth.scan import load_lps_head

    mesh_obj, texture = load_lps_head()
    truth, cov = render_textured(lps_camera(20.0, 0.0, 256), mesh_obj, texture)
    assert psnr(novel, truth, cov > 0.99) > 25.0
    vd = photo_dir / "novel_vd.png"
    assert (
        main(
            [
                *args,
                "--view",
                "novel",
                "--view-dependent",
                "--annotations",
                str(photo_dir / "photos.json"),
                "-o",
                str(vd),
            ]
        )
        == 0
    )
    assert psnr(load_image(vd), truth, cov > 0.99) > 25.0
    cyl = photo_dir / "cyl.png"
    assert (
        main(
            [
                "texture",
                "--annotations",
                str(photo_dir / "photos.json"),
                *common,
                "-o",
                str(cyl),
                "--kind",
                "cylindrical",
                "--texture-size",
                "512",
            ]
        )
        == 0
    )
    assert (photo_dir / "cyl.obj").is_file()
    assert "map_Kd cyl.png" in (photo_dir / "cyl.mtl").read_text()
    cyl_out = photo_dir / "novel_cyl.png"
    cyl_args = [
        "render",
        "--mesh",
        str(photo_dir / "cyl.obj"),
        "--texture",
        str(cyl),
        "--cameras",
        str(photo_dir / "cameras.json"),
    ]
    assert main([*cyl_args, "--view", "novel", "-o", str(cyl_out)]) == 0
    assert psnr(load_image(cyl_out), truth, cov > 0.99) > 25.0
    free = photo_dir / "free.png"
    assert (
        main(
            [
                *args,
                "--azimuth",
                "10",
                "--elevation",
                "5",
                "--target",
                "0",
                "-2",
                "-4",
                "--size",
                "128",
                "-o",
                str(free),
            ]
        )
        == 0
    )
    assert load_image(free).shape == (128, 128, 3)
    assert np.asarray(load_image(free)).mean() > 0.05


def test_bad_input_is_one_line(photo_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    mesh = str(data_root() / "data" / "lps-head" / "head.obj")
    bad = json.loads((photo_dir / "photos.json").read_text())
    bad["images"]["view0"]["width"] = 640
    (photo_dir / "bad.json").write_text(json.dumps(bad))
    code = main(
        [
            "texture",
            "--annotations",
            str(photo_dir / "bad.json"),
            "--cameras",
            str(photo_dir / "cameras.json"),
            "--mesh",
            mesh,
            "-o",
            str(photo_dir / "x.png"),
        ]
    )
    assert code == 1
    assert "is 512x512 but the annotations say 640x512" in capsys.readouterr().err
    code = main(
        [
            "render",
            "--mesh",
            mesh,
            "--texture",
            str(photo_dir / "view0.png"),
            "--cameras",
            str(photo_dir / "cameras.json"),
            "--view",
            "nope",
            "-o",
            str(photo_dir / "y.png"),
        ]
    )
    assert code == 1
    assert "no camera 'nope'" in capsys.readouterr().err


def test_texture_with_the_selection_blend(photo_dir: Path) -> None:
    """`--blend select` (each patch from its best photograph): with the true mesh and cameras the
    novel view is as close to the truth as the paper's average, within SELECT_SLACK_DB."""
    from facesynth.render import render_textured
    from facesynth.synth.scan import load_lps_head

    mesh = str(data_root() / "data" / "lps-head" / "head.obj")
    common = ["--cameras", str(photo_dir / "cameras.json"), "--mesh", mesh, "--mesh-scale", "100"]
    mesh_obj, texture = load_lps_head()
    truth, cov = render_textured(lps_camera(20.0, 0.0, 256), mesh_obj, texture)
    scores = {}
    textures = {}
    for blend in ("paper", "select"):
        tex, out = photo_dir / f"tex_{blend}.png", photo_dir / f"novel_{blend}.png"
        args = ["texture", "--annotations", str(photo_dir / "photos.json"), *common, "-o", str(tex)]
        assert main([*args, "--texture-size", "512", "--blend", blend]) == 0
        render = ["render", *common, "--texture", str(tex), "--view", "novel", "-o", str(out)]
        assert main(render) == 0
        scores[blend] = psnr(load_image(out), truth, cov > 0.99)
        textures[blend] = load_image(tex)
    assert scores["select"] > 25.0, scores
    # The option is honoured: not the paper's average under another name.
    assert np.abs(textures["select"] - textures["paper"]).max() > MIN_TEXTURE_DIFFERENCE
    # With the true shape nothing is out of register: taking each patch from one photograph
    # loses little to the paper's average (measured: 41.76 dB against 41.93; the multi-band
    # 41.80, 41.21 when its bands were split in each photograph).
    assert scores["select"] >= scores["paper"] - SELECT_SLACK_DB, scores
