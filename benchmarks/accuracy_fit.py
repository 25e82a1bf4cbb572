"""Fit accuracy (§2.2, §2.3): the figures behind issue 3's "Show".

Synthetic subjects (random identity, some with a mild expression), 5 cameras, σ = 0.5 px,
pose recovered with the default method; mean vertex error over the narrow face (ICT vertices
0-6705) after similarity alignment on that area, in millimetres, of

* the untouched template, the 13-point fit, and the fit with 13 + 99 refine points;
* the 13-point fit plus drawn curves (eyebrows, eyelids, lips, jawline, 3 views, 3 rounds);
* the same with the statistical shape prior (identity + expression modes);

and, on the real LPS head scan (outside the ICT modes), the mean surface distance of the fitted
narrow face with 13 and 112 points, with and without the prior.

Run: ``.venv/bin/python benchmarks/accuracy_fit.py [--subjects 10]``
"""

from __future__ import annotations

import argparse

import numpy as np

from facesynth.fit import face_error_mm, fit_annotations, warp_template
from facesynth.fit.prior import fit_shape_prior
from facesynth.fit.surface import closest_points_on_mesh, icp_similarity
from facesynth.geometry import Similarity
from facesynth.meshio import read_obj, triangulate
from facesynth.paths import data_root
from facesynth.pose import recover_pose
from facesynth.synth import MILD_EXPRESSIONS, make_scene
from facesynth.template import load_template

CURVES = [
    "right_eyebrow", "left_eyebrow", "right_upper_eyelid", "right_lower_eyelid", "left_upper_eyelid",
    "left_lower_eyelid", "outer_upper_lip", "outer_lower_lip", "inner_upper_lip", "inner_lower_lip",
    "jawline",
]  # fmt: skip
PRIOR = ("identity", "expression")


def synthetic(subjects: int, mild: bool) -> dict[str, float]:
    template = load_template()
    names = list(MILD_EXPRESSIONS)
    rows: dict[str, list[float]] = {}
    for k in range(subjects):
        expr = MILD_EXPRESSIONS[names[k % 3]] if mild else None
        scene = make_scene(
            600 + k, landmarks="pose13", refine="dense112", curves=CURVES, sigma_px=0.5, expression=expr
        )
        truth = scene.truth.subject_vertices
        cams = recover_pose(scene.annotations).to_camera_set()
        ann = scene.annotations
        points_only = type(ann)(ann.expression, ann.images, ann.points)
        no_refine = type(ann)(ann.expression, ann.images, ann.points_for("pose"), ann.curves)

        def err(a: object, cams: object = cams, truth: np.ndarray = truth, **kw: object) -> float:
            fit = fit_annotations(a, cams, template, **kw)  # type: ignore[arg-type]
            return face_error_mm(fit.vertices, truth)

        results = {
            "template": face_error_mm(template.vertices, truth),
            "13 points": err(points_only, refinements=0),
            "13 + 99 points": err(points_only, refinements=1),
            "13 points + curves": err(no_refine, refinements=3),
            "13 points, prior": err(points_only, refinements=0, prior=PRIOR),
            "13 + 99 points, prior": err(points_only, refinements=1, prior=PRIOR),
        }
        for key, value in results.items():
            rows.setdefault(key, []).append(value)
    return {k: float(np.mean(v)) for k, v in rows.items()}


def scan() -> dict[str, float]:
    template = load_template()
    mesh = read_obj(data_root() / "data" / "lps-head" / "head.obj")
    S = mesh.vertices * 100.0
    tris, _, _ = triangulate(mesh.faces)
    face = np.arange(6706)
    nose = template.landmark_set("pose13").vertices[6]
    start = Similarity(1.0, np.eye(3), S[np.argmax(S[:, 2])] - template.vertices[nose])
    sim = icp_similarity(template.vertices[face], S, tris, start, iterations=25)
    S_t = (S - sim.t) @ sim.R / sim.scale

    def surface_mm(v: np.ndarray) -> float:
        return float(10.0 * closest_points_on_mesh(v[face], S_t, tris).distances.mean())

    out = {"template": surface_mm(template.vertices)}
    for name, label in (("pose13", "13"), ("dense112", "112")):
        ids = template.landmark_set(name).vertices
        on_scan = closest_points_on_mesh(template.vertices[ids], S_t, tris).points
        targets = {int(v): p for v, p in zip(ids, on_scan, strict=True)}
        out[f"{label} points"] = surface_mm(warp_template(template, targets).vertices)
        base = fit_shape_prior(template, targets, modes=PRIOR).vertices
        out[f"{label} points, prior"] = surface_mm(
            warp_template(template, targets, base_vertices=base).vertices
        )
    return out


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--subjects", type=int, default=10)
    args = parser.parse_args()
    mild = synthetic(args.subjects, mild=True)
    ident = synthetic(args.subjects, mild=False)
    print(f"{'mean narrow-face error, mm':<28}{'mild expression':>17}{'identity only':>15}")
    for key in mild:
        print(f"{key:<28}{mild[key]:>17.2f}{ident[key]:>15.2f}")
    gain = 1.0 - mild["13 points + curves"] / mild["13 points"]
    print(f"curves improve on 13 points by {100 * gain:.0f} % (mild expressions)")
    print("\nLPS head scan, mean surface distance of the narrow face, mm")
    for key, value in scan().items():
        print(f"{key:<28}{value:>17.2f}")


if __name__ == "__main__":
    main()
