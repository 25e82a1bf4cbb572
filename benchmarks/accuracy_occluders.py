"""Hair in front of the skin: what the texture takes where some photographs see hair over the
skin and others the skin bare (issue 13, "no background in the texture", its hair's cousin).

Builds ``nersemble-038`` (a bob, three simultaneous views) and ``utwente-3cam/subject1``'s
neutral (short hair: nothing should change) from all their photographs, then textures each
fitted mesh twice, without and with :func:`facesynth.texture.occluders.reject_occluders`, and
prints per photograph the triangles it was left out of, the share of the candidate skin
(:func:`facesynth.texture.occluders.occluder_candidates`) whose texture is hair-dark (under
``DARK`` times the luminance of the skin's median there) and the
rejection's time. Turntables (without | with, one row each) go to
``artifacts/occluders_LABEL.png``; look at the jaw and the neck.

Run: ``.venv/bin/python benchmarks/accuracy_occluders.py``
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from facesynth.images import save_image
from facesynth.paths import data_root
from facesynth.project import add_photos, build_project, init_project
from facesynth.project.model import load_project
from facesynth.render import TexturedMesh, turntable
from facesynth.template import load_template
from facesynth.texture.atlas import prepare_views, texel_surface
from facesynth.texture.materials import template_textures
from facesynth.texture.occluders import occluder_candidates, reject_occluders
from facesynth.texture.parts import part_photos
from facesynth.texture.photos import load_photos

# A texel of the candidate skin darker than this share of its median luminance is hair-dark.
DARK = 0.5


def texel_luminance(mesh: TexturedMesh, texture: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """The luminance of the face texture's texels on ``triangles`` ((T,) bool)."""
    _, tris, u_offset = next(g for g in mesh.texture_groups() if g[0] == "M_Face")
    surface = texel_surface(mesh, texture.shape[0], triangles=tris, uv_offset=u_offset)
    on = triangles[surface.triangle]
    colours = texture.reshape(-1, 3)[surface.flat[on]]
    out: np.ndarray = colours @ np.array([0.2126, 0.7152, 0.0722])
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--artifacts", default="artifacts")
    args = parser.parse_args()
    out = Path(args.artifacts)
    out.mkdir(parents=True, exist_ok=True)
    ner = data_root() / "data" / "nersemble-038"
    ut = data_root() / "data" / "utwente-3cam" / "subject1" / "neutral"
    cases = {
        "nersemble038": ("laugh", [ner / f"view{k}.png" for k in ("0_left", "1_center", "2_right")]),
        "subject1": ("neutral", [ut / "left.jpg", ut / "middle.jpg", ut / "right.jpg"]),
    }
    template = load_template()
    with tempfile.TemporaryDirectory() as tmp:
        for label, (expression, files) in cases.items():
            root = Path(tmp) / label
            init_project(root, subject=label)
            add_photos(root, expression, files)
            t0 = time.perf_counter()
            report = build_project(root)
            if expression in report.failed:
                print(f"{label}: build failed: {report.failed[expression]}")
                continue
            print(f"{label}: built in {time.perf_counter() - t0:.1f} s")
            folder = load_project(root).folder(expression)
            vertices = folder.read_vertices()
            photos = folder.with_masks(load_photos(folder.load_annotations(), folder.load_cameras()))
            mesh = TexturedMesh.from_template(template, vertices)
            candidates = occluder_candidates(template, mesh.triangles)
            views = prepare_views(mesh, photos)
            t0 = time.perf_counter()
            parts = part_photos(template, vertices, photos, triangles=mesh.triangles)
            rejection = reject_occluders(mesh, views, candidates, parts)
            took = time.perf_counter() - t0
            print(
                f"  {rejection.candidates} candidate triangles; left out of: {rejection.dropped}; "
                f"rejection {1000 * took:.0f} ms"
            )
            changed = rejection.triangle_photos != parts
            rows = []
            reference = None
            for on in (False, True):
                _, textures = template_textures(template, vertices, photos, 1024, occluders=on)
                face = textures["M_Face"].texture
                lum = texel_luminance(mesh, face, candidates)
                # Dark: under half the skin's median luminance (the median without the drop, for both).
                reference = float(np.median(lum)) if reference is None else reference
                there = texel_luminance(mesh, face, changed)
                what = "dropped" if on else "kept   "
                dark_all = float(np.mean(lum < DARK * reference))
                dark_there = float(np.mean(there < DARK * reference))
                print(
                    f"  occluders {what}: dark share of the candidate skin {dark_all:.4f}; where a "
                    f"photograph was left out ({changed.sum()} triangles): luminance "
                    f"{np.mean(there) / reference:.3f} of the skin's median, dark share {dark_there:.3f}"
                )
                rows.append(
                    turntable(
                        mesh,
                        {k: t.texture for k, t in textures.items()},
                        size=320,
                        azimuths_deg=(-60, -30, 0, 30, 60),
                    )
                )
            save_image(out / f"occluders_{label}.png", np.concatenate(rows, axis=0))


if __name__ == "__main__":
    main()
