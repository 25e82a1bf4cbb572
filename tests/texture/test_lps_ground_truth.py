"""Ground truth from a real scan: photographs rendered from known cameras, one held out (issue 4)."""

from pathlib import Path

import pytest

from facesynth.images import save_image
from facesynth.render import rasterize, render_textured
from facesynth.synth.scan import lps_scene
from facesynth.texture import extract_atlas
from facesynth.texture.cylinder import extract_cylindrical
from facesynth.texture.metrics import psnr, seam_ratio, ssim, uv_islands
from facesynth.texture.view_dependent import ViewDependentRenderer

ATLAS_DB = 30.0
VIEW_DEPENDENT_DB = 32.0
ARTIFACTS = Path(__file__).resolve().parents[2] / "artifacts"

pytestmark = pytest.mark.slow


def test_held_out_view_is_reproduced() -> None:
    scene = lps_scene()
    train, held = scene.photos[:5], scene.photos[5]
    frag = rasterize(held.camera, scene.mesh.vertices, scene.mesh.triangles)
    points = frag.interpolate(scene.mesh.vertices, scene.mesh.triangles)
    # The face: covered pixels on the front of the head, between chin and forehead.
    face = frag.mask & (points[..., 2] > -2.0) & (points[..., 1] > -12.0) & (points[..., 1] < 8.0)
    assert face.mean() > 0.2
    atlas = extract_atlas(scene.mesh, train, size=2048)
    atlas_img, _ = render_textured(held.camera, scene.mesh, atlas.texture)
    vd_img, _ = ViewDependentRenderer(scene.mesh, train).render(held.camera)
    cyl, cyl_mesh = extract_cylindrical(scene.mesh, train, size=1024)
    cyl_img, _ = render_textured(held.camera, cyl_mesh, cyl.texture)
    gt = held.image
    scores = {
        "atlas PSNR dB": psnr(atlas_img, gt, face),
        "atlas SSIM": ssim(atlas_img, gt, face),
        "cylindrical PSNR dB": psnr(cyl_img, gt, face),
        "cylindrical SSIM": ssim(cyl_img, gt, face),
        "view-dependent PSNR dB": psnr(vd_img, gt, face),
        "view-dependent SSIM": ssim(vd_img, gt, face),
        "atlas seam ratio": seam_ratio(atlas_img, gt, frag, uv_islands(scene.mesh), face),
        "unseen texel fraction": atlas.unseen_fraction,
    }
    ARTIFACTS.mkdir(exist_ok=True)
    save_image(ARTIFACTS / "lps_heldout_truth.png", gt)
    save_image(ARTIFACTS / "lps_heldout_atlas.png", atlas_img)
    save_image(ARTIFACTS / "lps_heldout_view_dependent.png", vd_img)
    save_image(ARTIFACTS / "lps_atlas_texture.png", atlas.texture[::2, ::2])
    (ARTIFACTS / "lps_heldout_scores.txt").write_text(
        "\n".join(f"{k}: {v:.4f}" for k, v in scores.items()) + "\n"
    )
    assert scores["atlas PSNR dB"] >= ATLAS_DB
    assert scores["view-dependent PSNR dB"] >= VIEW_DEPENDENT_DB
    assert scores["atlas SSIM"] > 0.9
    assert scores["cylindrical PSNR dB"] >= ATLAS_DB  # no target given; it should match the atlas here
    assert scores["atlas seam ratio"] < 3.0
