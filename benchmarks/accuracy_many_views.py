"""Many photographs against few: does the texture get sharper with more views? (issue 13)

The LPS head scan (Lee Perry-Smith, CC BY 3.0) rendered with its own texture from 16 cameras
(azimuths -35 ... +35 deg, elevations -8 and +8 deg: dlib's detector gives up beyond about 40 deg
on this head) and, separately, from 3 of them. ``facesynth build`` runs on each set alone
(automatic landmarks, no view hints, no intrinsics: cameras and shape recovered, with their
errors of a few pixels). Each built model is then rendered into a held-out render (azimuth 10,
elevation 3; in neither set), textured with the paper's blend (§3.2) and with the multi-band
blend (the default), and compared with the held-out image over the face: PSNR, SSIM and
sharpness (mean gradient magnitude in the inner face, render over image; 1 is as sharp). The
held-out camera is either located from that image's landmarks, as a user would
(:func:`facesynth.project.holdout.holdout_check`), or the true one carried into the build's
frame by the similarity between the build's camera centres and the true ones (with the build's
focal length): that one measures the model, not the landmark detector. Also printed: the
build's cameras against the truth (relative rotations, focal length), and the sharpness band by
band (:func:`facesynth.texture.metrics.detail_by_band`: energy and correlation with the image in
each difference-of-Gaussians band; a render whose detail is misplaced by a pixel keeps its
energy and loses the correlation, so the band table tells sharp from merely busy). Pictures (image | fit |
template) go to ``artifacts/many_views_N_BLEND.png``.

The two builds differ in their shapes as well as in their photographs, and a shape that is wrong
moves and stretches the detail it carries (a render is no less "sharp" for that). So the
16-view build's mesh is also textured from only the 3 photographs of the small set (all among
the 16; their registered cameras are the 16-view build's) and rendered with the true camera:
more photographs against fewer on the same surface ("same mesh" rows). And each build is
rendered view-dependently (§3.3: the photographs nearest the view blended per pixel,
:class:`facesynth.texture.view_dependent.ViewDependentRenderer`, registered as the texture's
are, the multi-band texture where they do not see) with the true camera ("view-dependent" rows).

Run: ``.venv/bin/python benchmarks/accuracy_many_views.py [--size 512]``
"""

from __future__ import annotations

import argparse
import itertools
import tempfile
import time
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from facesynth.camera import Camera
from facesynth.camera_file import load_cameras
from facesynth.geometry import similarity_align
from facesynth.images import Photo, save_image
from facesynth.project import add_photos, build_project, init_project
from facesynth.project.holdout import (
    HoldoutResult,
    HoldoutScore,
    holdout_check,
    save_side_by_side,
    score_render,
)
from facesynth.render import TexturedMesh
from facesynth.rotation import rotation_angle_deg
from facesynth.synth.scan import lps_scene
from facesynth.template import Template
from facesynth.texture import BLENDS
from facesynth.texture.metrics import BAND_EDGES_PX, BandDetail, detail_by_band

SIXTEEN = tuple((float(az), float(el)) for el in (-8, 8) for az in range(-35, 36, 10))
THREE = ((-25.0, 8.0), (5.0, -8.0), (25.0, 8.0))
HELD_OUT = (10.0, 3.0)
ALL = (*SIXTEEN, HELD_OUT)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--size", type=int, default=512, help="render size, pixels (default 512)")
    parser.add_argument("--artifacts", default="artifacts")
    args = parser.parse_args()
    out = Path(args.artifacts)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    scene = lps_scene(ALL, size=args.size)
    print(f"rendered {len(scene.photos)} views at {args.size}^2 in {time.perf_counter() - t0:.1f} s")
    rows: list[tuple[str, str, str, HoldoutScore]] = []
    bands: dict[tuple[str, str, str], BandDetail] = {}
    with tempfile.TemporaryDirectory() as tmp:
        files = {}
        for view, photo in zip(ALL, scene.photos, strict=True):
            f = Path(tmp) / f"az{view[0]:.0f}_el{view[1]:.0f}.png"
            save_image(f, photo.image)
            files[view] = f
        for label, views in (("16", SIXTEEN), ("3", THREE)):
            root = Path(tmp) / f"lps{label}"
            init_project(root, subject="lps")
            add_photos(root, "neutral", [files[v] for v in views])
            t0 = time.perf_counter()
            report = build_project(root)
            built = time.perf_counter() - t0
            if report.failed:
                print(f"{label} views: build failed: {report.failed}")
                continue
            print(f"{label} views: built in {built:.1f} s")
            cams = load_cameras(root / "expressions" / "neutral" / "cameras.json").cameras
            truth = {f"az{v[0]:.0f}_el{v[1]:.0f}": scene.photos[ALL.index(v)].camera for v in views}
            rel = [
                rotation_angle_deg(cams[n].R @ cams[ref].R.T, truth[n].R @ truth[ref].R.T)
                for n in cams
                for ref in cams
            ]
            focal = float(np.median([c.f for c in cams.values()]))
            true_f = scene.photos[0].camera.f
            print(
                f"{label} views: relative rotation error up to {np.max(rel):.2f} deg, focal length "
                f"{focal:.0f} px (truth {true_f:.0f})"
            )
            held = _in_build_frame(scene.photos[-1].camera, cams, truth, focal)
            for blend in BLENDS:
                for how, camera in (("located", None), ("true", held)):
                    r = holdout_check(root, "neutral", files[HELD_OUT], blend=blend, camera=camera)
                    if how == "located":
                        save_side_by_side(
                            out / f"many_views_{label}_{blend}.png", r.photo, r.renders, r.region
                        )
                    rows.append((label, blend, how, r.scores["fit"]))
                    bands[label, blend, how] = detail_by_band(r.renders["fit"], r.photo, r.inner)
            if label == "16":
                rows += _same_mesh_rows(root, held, r)
            rows.append((f"{label} (view-dep.)", "-", "true", _view_dependent_score(root, held, r)))
    print(
        f"{'views':>14} {'blend':>10} {'camera':>8} {'PSNR':>7} {'SSIM':>6} {'sharpness':>9} {'coverage':>8}"
    )
    for label, blend_name, how, s in rows:
        print(
            f"{label:>14} {blend_name:>10} {how:>8} {s.psnr_db:7.2f} {s.ssim:6.3f} "
            f"{s.sharpness:9.3f} {s.coverage:8.3f}"
        )
    # Sharpness band by band: energy counts detail that is there, correlation detail in place.
    edges = BAND_EDGES_PX
    names = [f"<{edges[0]:g}", *(f"{a:g}-{b:g}" for a, b in itertools.pairwise(edges)), f">{edges[-1]:g}"]
    print("detail by band (px), render over image: energy / correlation")
    print(f"{'views':>5} {'blend':>10} {'camera':>8} " + " ".join(f"{n:>11}" for n in names))
    for key, d in bands.items():
        cells = " ".join(f"{e:5.3f}/{c:5.3f}" for e, c in zip(d.energy, d.correlation, strict=True))
        print(f"{key[0]:>5} {key[1]:>10} {key[2]:>8} {cells}")


def _built(root: Path) -> tuple[Template, TexturedMesh, list[Photo]]:
    """The template, the built neutral mesh and the photographs it was built from."""
    from facesynth.project.locate import model_photos
    from facesynth.project.model import load_project
    from facesynth.template import load_template

    project = load_project(root)
    folder = project.folder("neutral")
    template = load_template()
    mesh = TexturedMesh.from_template(template, folder.read_vertices())
    return template, mesh, model_photos(project, "neutral", folder.load_cameras())


def _same_mesh_rows(
    root: Path, camera: Camera, reference: HoldoutResult
) -> list[tuple[str, str, str, HoldoutScore]]:
    """The 16-view build's mesh textured from all its photographs and from the 3 of the small
    set (each set registered on its own, as the build would), each blend, rendered with
    ``camera`` and scored over ``reference``'s regions."""
    from facesynth.render import render_textured
    from facesynth.texture.materials import template_textures
    from facesynth.texture.registration import register_photos

    template, mesh, photos = _built(root)
    few = {f"az{v[0]:.0f}_el{v[1]:.0f}" for v in THREE}
    subsets = {"16 (same mesh)": photos, "3 (same mesh)": [p for p in photos if Path(p.name).stem in few]}
    rows: list[tuple[str, str, str, HoldoutScore]] = []
    for label, subset in subsets.items():
        registered = register_photos(mesh, subset).photos
        for blend in BLENDS:
            _, textures = template_textures(
                template, mesh.vertices, registered, 1024, blend=blend, register=False
            )
            render, coverage = render_textured(camera, mesh, {n: t.texture for n, t in textures.items()})
            score = score_render(render, coverage, reference.photo, reference.region, reference.inner)
            rows.append((label, blend, "true", score))
    return rows


def _view_dependent_score(root: Path, camera: Camera, reference: HoldoutResult) -> HoldoutScore:
    """The build rendered view-dependently with ``camera``, scored over ``reference``'s regions."""
    from facesynth.texture.materials import template_textures
    from facesynth.texture.parts import part_photos
    from facesynth.texture.registration import register_photos
    from facesynth.texture.view_dependent import ViewDependentRenderer

    template, mesh, photos = _built(root)
    registered = register_photos(mesh, photos).photos
    _, textures = template_textures(template, mesh.vertices, registered, 1024, register=False)
    renderer = ViewDependentRenderer(
        mesh,
        registered,
        triangle_photos=part_photos(template, mesh.vertices, registered, triangles=mesh.triangles),
    )
    render, coverage = renderer.render(camera, fallback_texture={n: t.texture for n, t in textures.items()})
    return score_render(render, coverage, reference.photo, reference.region, reference.inner)


def _in_build_frame(
    held: Camera, cams: Mapping[str, Camera], truth: Mapping[str, Camera], focal: float
) -> Camera:
    """The true held-out camera in the build's frame: the similarity taking the true camera
    centres onto the build's, with the build's focal length (what a user rendering a new view of
    the model would use). Cameras that are wrong leave it wrong."""
    names = list(cams)
    sim = similarity_align(
        np.array([truth[n].centre for n in names]), np.array([cams[n].centre for n in names])
    )
    return held.transformed(sim.scale, sim.R, sim.t).replace(f=focal)


if __name__ == "__main__":
    main()
