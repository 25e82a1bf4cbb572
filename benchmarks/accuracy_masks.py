"""Background in the texture, with and without person masks (issue 13, "Background").

The LPS head scan (CC BY 3.0) is rendered over a saturated green from eight cameras within 35
degrees of frontal, and ``facesynth build`` runs on the renders alone (automatic landmarks, no
view hints, no intrinsics), once with person masks (the default) and once without. Printed per
build: the fraction of the skin's and the back of the head's texels (inside their UV islands)
within a colour distance of the green; and how well the masks the build cut match the truth (the
scan's coverage in each render): IoU, median over the views.

Run: ``.venv/bin/python benchmarks/accuracy_masks.py``
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from facesynth.images import load_image, save_image
from facesynth.project import BuildSettings, add_photos, build_project, init_project
from facesynth.project.layout import ExpressionFolder
from facesynth.render import TexturedMesh, rasterize_uv, render_textured
from facesynth.synth.scan import load_lps_head, lps_camera
from facesynth.template import load_template

GREEN = np.array([0.0, 1.0, 0.0])
# A texel this close to the background colour (RGB distance, 0..sqrt(3)) has taken it.
NEAR = 0.35
VIEWS = (
    (-35.0, 4.0),
    (-25.0, -4.0),
    (-15.0, 6.0),
    (-5.0, -3.0),
    (5.0, 5.0),
    (15.0, -5.0),
    (25.0, 3.0),
    (35.0, -2.0),
)


def background_fraction(folder: ExpressionFolder, size: int) -> dict[str, float]:
    """Per head material: the fraction of texels inside its UV islands near the background colour."""
    template = load_template()
    mesh = TexturedMesh.from_template(template)
    out = {}
    for name, tris, u_offset in mesh.texture_groups():
        if name not in ("M_Face", "M_BackHead"):
            continue
        frag = rasterize_uv(mesh.uvs - np.array([u_offset, 0.0]), mesh.triangle_uvs[tris], (size, size))
        inside = frag.triangle >= 0
        texture = load_image(folder.texture_files()[name])
        near = np.linalg.norm(texture - GREEN, axis=2) < NEAR
        out[name] = float(near[inside].mean())
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--size", type=int, default=768, help="render size, pixels")
    parser.add_argument("--texture-size", type=int, default=512)
    args = parser.parse_args()
    mesh, texture = load_lps_head()
    with tempfile.TemporaryDirectory() as tmp:
        files, truth = [], {}
        for k, (az, el) in enumerate(VIEWS):
            cam = lps_camera(az, el, args.size)
            image, cover = render_textured(cam, mesh, texture, supersample=2)
            image = image * cover[..., None] + GREEN * (1.0 - cover[..., None])
            files.append(Path(tmp) / f"cam{k}.png")
            save_image(files[-1], image)
            truth[f"cam{k}"] = cover > 0.5
        for label, masks in (("without person masks", False), ("with person masks", True)):
            root = Path(tmp) / label.replace(" ", "-")
            init_project(
                root,
                subject="lps",
                settings=BuildSettings(person_masks=masks, texture_size=args.texture_size),
            )
            add_photos(root, "neutral", files)
            t0 = time.perf_counter()
            report = build_project(root)
            if report.failed:
                print(f"{label}: build failed: {report.failed}")
                continue
            folder = ExpressionFolder(root / "expressions" / "neutral")
            fractions = background_fraction(folder, args.texture_size)
            line = ", ".join(f"{m} {100 * f:.2f} %" for m, f in fractions.items())
            iou = ""
            if masks:
                ious = [
                    float((cut & t).sum() / (cut | t).sum())
                    for v, t in truth.items()
                    if (cut := folder.load_mask(v, args.size, args.size)) is not None
                ]
                iou = f"; masks against the truth: IoU median {np.median(ious):.3f}, worst {min(ious):.3f}"
            print(
                f"{label:>21}: build {time.perf_counter() - t0:.1f} s; texels near the background: "
                f"{line}{iou}"
            )


if __name__ == "__main__":
    main()
