"""Pose accuracy over random scenes: the figures behind issue 2's "Show".

5 cameras, σ = 0.5 px, 1024² images; errors after similarity alignment of the world on the
points seen in two or more views. For each point set, prints the median rotation error and
median relative focal-length error of the paper's method, of LM, and of a maximum-likelihood
bundle adjustment started at the truth (what the noise allows), plus the worst ratio of the
paper's RMS to LM's.

Run: ``.venv/bin/python benchmarks/accuracy_pose.py [--scenes 20]``
"""

from __future__ import annotations

import argparse

import numpy as np

from facesynth.pose import build_problem, bundle_adjust, compare_poses, recover_pose
from facesynth.pose.state import PoseState
from facesynth.synth import make_scene
from facesynth.template import load_template


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--scenes", type=int, default=20)
    parser.add_argument("--seed", type=int, default=1000)
    args = parser.parse_args()
    template = load_template()
    print(f"{'points':<10}{'method':<16}{'median rot °':>14}{'median f err':>14}{'max rms ratio':>15}")
    for points in ("pose13", "ibug68", "dense112"):
        rot: dict[str, list[float]] = {"paper": [], "lm": [], "ML from truth": []}
        foc: dict[str, list[float]] = {"paper": [], "lm": [], "ML from truth": []}
        ratios = []
        for seed in range(args.seed, args.seed + args.scenes):
            scene = make_scene(seed, landmarks=points, sigma_px=0.5)
            rms = {}
            for method in ("paper", "lm"):
                result = recover_pose(scene.annotations, method=method)
                if not result.ok:
                    print(f"  seed {seed} {method}: {result.failure}")
                    continue
                cmp = compare_poses(
                    result.cameras, result.points, scene.truth.cameras, scene.truth.points,
                    result.multi_view_points(),
                )  # fmt: skip
                rot[method] += cmp.rotation_error_deg.values()
                foc[method] += cmp.focal_error.values()
                rms[method] = result.rms_px
            ratios.append(rms["paper"] / rms["lm"])
            problem = build_problem(scene.annotations, template.vertices)
            cams = [scene.truth.cameras[n] for n in problem.image_names]
            true_pts = np.array([scene.truth.points[int(v)] for v in problem.vertex_ids])
            state, _ = bundle_adjust(problem, PoseState.from_cameras(cams, true_pts), prior_points=true_pts)
            found = dict(zip(problem.image_names, state.cameras(problem), strict=True))
            pts = {int(v): state.points[j] for j, v in enumerate(problem.vertex_ids)}
            multi = [
                int(v) for v, n in zip(problem.vertex_ids, problem.views_per_point(), strict=True) if n > 1
            ]
            cmp = compare_poses(found, pts, scene.truth.cameras, scene.truth.points, multi)
            rot["ML from truth"] += cmp.rotation_error_deg.values()
            foc["ML from truth"] += cmp.focal_error.values()
        for method in rot:
            ratio = f"{max(ratios):15.4f}" if method == "paper" else ""
            med_rot, med_f = np.median(rot[method]), 100 * np.median(foc[method])
            print(f"{points:<10}{method:<16}{med_rot:14.3f}{med_f:13.2f}%{ratio}")


if __name__ == "__main__":
    main()
