"""Pose recovery timings: the paper's method, LM, and OpenCV's solvePnP as the easy-case reference.

For 5 views x 13 points and 5 views x 112 points (σ = 0.5 px, 1024² images), over several
random scenes, prints the median wall time of

* ``paper``: ``recover_pose(method="paper")``, the whole call (validation, initialisation from
  the view hints, the five-stage iteration, gauge alignment, checks and focal uncertainties);
* ``paper core``: the initialisation plus the compiled five-stage iteration alone;
* ``paper numpy``: the same iteration in plain numpy stages (the readable reference), per sweep;
* ``lm``: ``recover_pose(method="lm")`` (the paper's method followed by bundle adjustment);
* ``opencv``: ``cv2.solvePnP`` for each view given the *true* 3D points and focal lengths,
  an easier problem (no structure, no focal lengths) used as the reference;

and their ratios to OpenCV, all measured in this run. Targets (issue 2, 5 x 13 on 2 cores):
paper <= 20 ms, LM <= 50 ms.

Run: ``.venv/bin/python benchmarks/bench_pose.py [--scenes N] [--repeat R]``
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import argparse
import statistics
import time
from collections.abc import Callable
from functools import partial

import cv2
import numpy as np

from _timing import median_seconds
from facesynth.pose import build_problem, recover_pose
from facesynth.pose.init import initial_state
from facesynth.pose.paper import solve_paper
from facesynth.synth import SyntheticScene, make_scene
from facesynth.template import load_template


def best_of(fn: Callable[[], object], repeat: int) -> float:
    """Median wall time of ``repeat`` calls, in milliseconds."""
    return 1e3 * median_seconds(fn, repeat)


def opencv_pnp(scene: SyntheticScene) -> None:
    for name, cam in scene.truth.cameras.items():
        obj = np.array([scene.truth.points[p.vertex] for p in scene.annotations.points if name in p.at])
        img = np.array([p.at[name] for p in scene.annotations.points if name in p.at])
        ok, _, _ = cv2.solvePnP(obj, img, cam.K, None, flags=cv2.SOLVEPNP_ITERATIVE)
        assert ok


def paper_core(scene: SyntheticScene, vertices: np.ndarray) -> int:
    problem = build_problem(scene.annotations, vertices)
    return solve_paper(problem, initial_state(problem, "per-camera")).iterations


def per_sweep(scene: SyntheticScene, vertices: np.ndarray, sweeps: int) -> tuple[float, float]:
    """Milliseconds per plain sweep: (numpy stages, compiled kernel)."""
    problem = build_problem(scene.annotations, vertices)
    out = []
    for compiled in (False, True):
        state = initial_state(problem, "per-camera")
        start = time.perf_counter()
        solve_paper(
            problem, state, max_iterations=sweeps, rtol=0.0, atol_px=0.0, acceleration=0, compiled=compiled
        )
        out.append(1e3 * (time.perf_counter() - start) / sweeps)
    return out[0], out[1]


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--scenes", type=int, default=10)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()
    template = load_template()
    warm = make_scene(0)
    recover_pose(warm.annotations, method="lm")  # compile / load the kernels outside the timings

    print(f"{'problem':<16}{'method':<14}{'median ms':>10}{'x opencv':>10}   notes")
    for points, label in (("pose13", "5 views x 13"), ("dense112", "5 views x 112")):
        rows: dict[str, list[float]] = {"paper": [], "paper core": [], "lm": [], "opencv": []}
        iters: list[int] = []
        for seed in range(args.scenes):
            scene = make_scene(100 + seed, landmarks=points, sigma_px=0.5)
            ann = scene.annotations
            rows["paper"].append(best_of(partial(recover_pose, ann, method="paper"), args.repeat))
            rows["paper core"].append(best_of(partial(paper_core, scene, template.vertices), args.repeat))
            rows["lm"].append(best_of(partial(recover_pose, ann, method="lm"), args.repeat))
            rows["opencv"].append(best_of(partial(opencv_pnp, scene), args.repeat))
            iters.append(paper_core(scene, template.vertices))
        numpy_ms, kernel_ms = per_sweep(
            make_scene(100, landmarks=points, sigma_px=0.5), template.vertices, 200
        )
        ref = statistics.median(rows["opencv"])
        for method, values in rows.items():
            med = statistics.median(values)
            note = ""
            if method == "paper core":
                note = f"median {int(statistics.median(iters))} sweeps"
            if method == "opencv":
                note = "solvePnP per view, true 3D points and focal lengths"
            print(f"{label:<16}{method:<14}{med:>10.2f}{med / ref:>10.1f}   {note}")
        print(
            f"{label:<16}{'sweep':<14}{kernel_ms:>10.4f}{'':>10}   compiled; numpy stages "
            f"{numpy_ms:.3f} ms per sweep ({numpy_ms / kernel_ms:.0f}x slower)"
        )


if __name__ == "__main__":
    main()
