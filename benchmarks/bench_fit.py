"""RBF fitting timings (§2.2): solve and evaluate on all 26,719 template vertices.

For 13, 112 and 300 centres on the narrow face, prints the median time to fit Eq. (3) and to
evaluate it at every template vertex, for the paper's kernel and the linear one, against
``scipy.interpolate.RBFInterpolator`` (linear kernel, degree-1 polynomial: the same interpolant
as facesynth's linear kernel) and a plain numpy evaluation (cdist, kernel, matmul), measured
in the same run. Target (issue 3): evaluation <= 30 ms for 112 centres.

Then the solve alone at 2,000 centres anywhere on the head (a fit with stereo points and
silhouettes has 1,500-2,500): the reduced system solved by Cholesky (the default where it is
definite and well conditioned) against its eigendecomposition (what every solve used before),
and scipy's RBFInterpolator (linear), measured in the same run.

Last, the triangulation of 3,000 stereo points in three views (§2.3): all at once
(``triangulate_many``) against one at a time (``triangulate``), in the same run.

Run: ``.venv/bin/python benchmarks/bench_fit.py [--repeat R]``
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import argparse
from collections.abc import Callable
from functools import partial
from unittest import mock

import numpy as np
from scipy.interpolate import RBFInterpolator
from scipy.spatial.distance import cdist

import facesynth  # noqa: F401  (applies the BLAS thread policy before numpy work)
from _timing import median_seconds
from facesynth.camera import Camera
from facesynth.fit import KERNELS, RBFInterpolant, fit_rbf, triangulate
from facesynth.fit import rbf as rbf_module
from facesynth.fit.triangulate import triangulate_many
from facesynth.rotation import rodrigues
from facesynth.template import load_template


def median_ms(fn: Callable[[], object], repeat: int) -> float:
    """Median wall time of ``repeat`` calls, in milliseconds."""
    return 1e3 * median_seconds(fn, repeat)


def naive_eval(f: RBFInterpolant, points: np.ndarray) -> np.ndarray:
    """The same sum as one numpy expression: distances, kernel, matrix product."""
    out: np.ndarray = (
        points @ f.M.T + f.t + KERNELS[f.kernel](cdist(points, f.centres), f.scale) @ f.coefficients
    )
    return out


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args()
    template = load_template()
    V = template.vertices
    rng = np.random.default_rng(0)
    print(f"{'centres':>8} {'what':<34}{'fit ms':>9}{'eval ms':>9}{'eval vs scipy':>15}")
    for n in (13, 112, 300):
        ids = rng.choice(6706, n, replace=False)
        p, u = V[ids], rng.normal(0.0, 0.3, (n, 3))
        ref = RBFInterpolator(p, u, kernel="linear", degree=1)
        ref_fit = median_ms(partial(RBFInterpolator, p, u, kernel="linear", degree=1), args.repeat)
        ref_eval = median_ms(partial(ref, V), args.repeat)
        for kernel in ("paper", "linear"):
            f = fit_rbf(p, u, kernel=kernel)
            f(V)  # load the compiled kernel
            fit_ms = median_ms(partial(fit_rbf, p, u, kernel=kernel), args.repeat)
            eval_ms = median_ms(partial(f, V), args.repeat)
            print(
                f"{n:>8} {'facesynth ' + kernel:<34}{fit_ms:>9.2f}{eval_ms:>9.2f}{ref_eval / eval_ms:>14.1f}x"
            )
            if kernel == "linear":
                err = float(np.abs(f(V) - ref(V)).max())
                print(f"{'':>8} {'  max difference from scipy (cm)':<34}{err:>9.1e}")
        paper = fit_rbf(p, u, kernel="paper")
        naive = median_ms(partial(naive_eval, paper, V), args.repeat)
        print(
            f"{n:>8} {'numpy cdist + exp + matmul (paper)':<34}{'':>9}{naive:>9.2f}{ref_eval / naive:>14.1f}x"
        )
        print(f"{n:>8} {'scipy RBFInterpolator (linear)':<34}{ref_fit:>9.2f}{ref_eval:>9.2f}{1.0:>14.1f}x")

    n = 2000
    ids = rng.choice(len(V), n, replace=False)
    p, u = V[ids], rng.normal(0.0, 0.3, (n, 3))
    repeat = max(3, args.repeat // 2)
    print(f"\n{'centres':>8} {'solve':<34}{'fit ms':>9}{'vs eigen':>10}")
    for solved in ("paper", "linear"):
        fast = median_ms(partial(fit_rbf, p, u, kernel=solved), repeat)
        with mock.patch.object(rbf_module, "_definite_solve", return_value=None):
            eigen = median_ms(partial(fit_rbf, p, u, kernel=solved), repeat)
            slow = fit_rbf(p, u, kernel=solved)
        diff = float(np.abs(fit_rbf(p, u, kernel=solved)(V[::20]) - slow(V[::20])).max())
        print(f"{n:>8} {'facesynth ' + solved + ', Cholesky':<34}{fast:>9.1f}{eigen / fast:>9.1f}x")
        print(f"{n:>8} {'facesynth ' + solved + ', eigen':<34}{eigen:>9.1f}{1.0:>9.1f}x")
        print(f"{'':>8} {'  max difference (cm)':<34}{diff:>9.1e}")
    ref_fit = median_ms(partial(RBFInterpolator, p, u, kernel="linear", degree=1), repeat)
    print(f"{n:>8} {'scipy RBFInterpolator (linear)':<34}{ref_fit:>9.1f}")

    # Triangulating the stereo points (§2.3): 3,000 points in three views, some unseen in one.
    cams = [
        Camera.centred(rodrigues(np.radians([0.0, a, 0.0])), np.array([0.0, 0.0, 60.0]), 1000.0, 512, 512)
        for a in (-25.0, 0.0, 25.0)
    ]
    pts = V[rng.choice(len(V), 3000, replace=False)] - V.mean(axis=0)
    pixels = np.stack([c.project(pts) + rng.normal(0.0, 0.5, (3000, 2)) for c in cams], axis=1)
    pixels[rng.random((3000, 3)) < 0.2] = np.nan

    def one_at_a_time() -> None:
        for px in pixels:
            seen = np.all(np.isfinite(px), axis=1)
            if seen.sum() >= 2:
                triangulate([c for c, s in zip(cams, seen, strict=True) if s], px[seen])

    batch = median_ms(partial(triangulate_many, cams, pixels), repeat)
    loop = median_ms(one_at_a_time, repeat)
    print(f"\n{'points':>8} {'triangulate':<34}{'ms':>9}{'vs loop':>10}")
    print(f"{3000:>8} {'triangulate_many (vectorised)':<34}{batch:>9.1f}{loop / batch:>9.1f}x")
    print(f"{3000:>8} {'triangulate, one at a time':<34}{loop:>9.1f}{1.0:>9.1f}x")


if __name__ == "__main__":
    main()
