"""Per-material textures on the ICT template: its eyes share the face's UV square."""

import numpy as np
from scipy.ndimage import gaussian_filter

from facesynth.camera import Camera
from facesynth.render import TexturedMesh, rasterize, render_textured
from facesynth.rotation import view_direction, view_rotation
from facesynth.texture import Photo
from facesynth.texture.materials import extract_material_textures
from facesynth.texture.metrics import psnr


def camera(az: float, el: float) -> Camera:
    R = view_rotation(az, el)
    centre = np.array([0.0, 2.0, 4.0]) + 60.0 * view_direction(az, el)
    return Camera.centred(R, -R @ centre, 1800.0, 384, 384)


def test_every_material_gets_its_own_texture_and_the_eyes_are_not_skin(template) -> None:
    mesh = TexturedMesh.from_template(template)
    groups = {name for name, _, _ in mesh.texture_groups()}
    assert {"M_Face", "M_ScleraLeft", "M_IrisLeft", "M_Teeth", "M_BackHead"} <= groups
    rng = np.random.default_rng(0)
    truth = {
        name: np.clip(gaussian_filter(rng.uniform(0, 1, (128, 128, 3)), (6, 6, 0)) * 2 - 0.5, 0, 1).astype(
            np.float32
        )
        for name in groups
    }
    # ICT's outer eyeball shell (sclera and cornea) covers the iris; paint it a flat colour.
    truth["M_ScleraLeft"] = np.full((128, 128, 3), (0.1, 0.3, 0.9), dtype=np.float32)
    views = [(-50, 5), (-20, -5), (0, 10), (25, 0), (55, 5)]
    photos = []
    for k, (az, el) in enumerate(views):
        cam = camera(az, el)
        image, _ = render_textured(cam, mesh, truth, supersample=2)
        photos.append(Photo(f"view{k}", cam, image.astype(np.float32)))
    textures = extract_material_textures(mesh, photos, size=256, colour_consistency=False)
    held = camera(10, 3)
    expect, _ = render_textured(held, mesh, truth)
    got, _ = render_textured(held, mesh, {n: t.texture for n, t in textures.items()})
    frag = rasterize(held, mesh.vertices, mesh.triangles)
    face_tris = np.isin(mesh.triangle_material, [template.materials.index("M_Face")])
    face = frag.mask & face_tris[np.maximum(frag.triangle, 0)]
    assert psnr(got, expect, face) > 28.0
    eye = frag.mask & (
        mesh.triangle_material[np.maximum(frag.triangle, 0)] == template.materials.index("M_ScleraLeft")
    )
    assert eye.sum() > 20
    # Textured from its own texture, not from the skin it shares UV space with.
    np.testing.assert_allclose(np.median(got[eye], axis=0), (0.1, 0.3, 0.9), atol=0.08)


def test_cli_textures_a_fitted_template_mesh_per_material(template, tmp_path, capsys) -> None:
    import json

    from facesynth.camera_file import CameraSet, save_cameras
    from facesynth.cli import main
    from facesynth.images import load_image, save_image
    from facesynth.meshio import read_mtl_textures, write_obj

    mesh = TexturedMesh.from_template(template)
    groups = [name for name, _, _ in mesh.texture_groups()]
    truth = {
        n: np.full((64, 64, 3), (0.2 + 0.05 * (k % 10), 0.5, 0.3), dtype=np.float32)
        for k, n in enumerate(groups)
    }
    truth["M_Face"] = np.full((64, 64, 3), (0.8, 0.6, 0.5), dtype=np.float32)
    cams, images = {}, {}
    for k, az in enumerate((-40, 0, 40)):
        cam = camera(az, 5)
        image, _ = render_textured(cam, mesh, truth)
        save_image(tmp_path / f"v{k}.png", image)
        cams[f"v{k}"] = cam
        images[f"v{k}"] = {"path": f"v{k}.png", "width": 384, "height": 384}
    cams["novel"] = camera(15, 0)
    save_cameras(tmp_path / "cams.json", CameraSet(cameras=cams))
    doc = {"format": "facesynth/annotations@1", "expression": "neutral", "images": images}
    (tmp_path / "photos.json").write_text(json.dumps(doc))
    write_obj(tmp_path / "head.obj", template, template.vertices)
    common = ["--cameras", str(tmp_path / "cams.json"), "--mesh", str(tmp_path / "head.obj")]
    assert (
        main(
            [
                "texture",
                "--annotations",
                str(tmp_path / "photos.json"),
                *common,
                "-o",
                str(tmp_path / "skin.png"),
                "--texture-size",
                "128",
            ]
        )
        == 0
    )
    said = capsys.readouterr().out
    assert "one texture per material" in said
    assert "photographs registered" in said
    # One naming scheme with the build (facesynth.meshio.texture_file_names): the largest
    # material's texture is the output itself, the others STEM_MATERIAL.png, all in the MTL.
    mtl = read_mtl_textures(tmp_path / "skin.mtl")
    assert next(iter(mtl.items())) == ("M_Face", "skin.png")
    assert mtl["M_ScleraLeft"] == "skin_M_ScleraLeft.png"
    assert all((tmp_path / file).is_file() for file in mtl.values())
    assert not (tmp_path / "skin_M_Face.png").exists()
    out = tmp_path / "novel.png"
    assert (
        main(
            [
                "render",
                "--mesh",
                str(tmp_path / "head.obj"),
                "--texture",
                str(tmp_path / "skin.png"),
                "--cameras",
                str(tmp_path / "cams.json"),
                "--view",
                "novel",
                "-o",
                str(out),
            ]
        )
        == 0
    )
    expect, cov = render_textured(cams["novel"], mesh, truth)
    assert psnr(load_image(out), expect, cov > 0.99) > 30.0
    # The paper's blend of the photographs as placed, on request.
    plain = [
        "texture",
        "--annotations",
        str(tmp_path / "photos.json"),
        *common,
        "-o",
        str(tmp_path / "p.png"),
    ]
    capsys.readouterr()
    assert main([*plain, "--texture-size", "128", "--blend", "paper", "--no-register"]) == 0
    assert "registered" not in capsys.readouterr().out
    assert (tmp_path / "p.png").is_file()


def test_the_fill_takes_only_the_photographs_each_part_allows(template) -> None:
    """The §3.4-style part assignment limits the fill's vertex colours as it limits the texels:
    a part allowed only the blue photograph fills blue, not the mix of red and blue."""
    from facesynth.texture.atlas import prepare_views
    from facesynth.texture.materials import _surface_fill, vertex_photos

    mesh = TexturedMesh.from_template(template)
    photos = []
    for k, (az, colour) in enumerate(((-10.0, (0.9, 0.1, 0.1)), (10.0, (0.1, 0.1, 0.9)))):
        cam = camera(az, 0.0)
        photos.append(Photo(f"view{k}", cam, np.full((384, 384, 3), colour, dtype=np.float32)))
    views = prepare_views(mesh, photos)
    region = np.zeros(len(mesh.vertices), dtype=bool)
    region[template.region("face")] = True
    free, _ = _surface_fill(mesh, views, region, colour_consistency=False)
    only_blue = np.full(len(mesh.triangles), 0b10, dtype=np.int64)
    blue, _ = _surface_fill(mesh, views, region, colour_consistency=False, triangle_photos=only_blue)
    seen = free.known & blue.known
    assert seen.sum() > 500
    assert np.median(free.colours[seen, 0]) > 0.3  # both photographs: some red in it
    np.testing.assert_allclose(blue.colours[seen], np.tile((0.1, 0.1, 0.9), (seen.sum(), 1)), atol=0.02)
    # A vertex is limited by every triangle around it.
    tris = np.array([[0, 1, 2], [1, 2, 3]])
    limited = vertex_photos(tris, np.array([0b01, 0b11]), 5)
    np.testing.assert_array_equal(limited, [0b01, 0b01, 0b01, 0b11, -1])
