"""Batch builds on Dask against the sequential builds (issue 17, "Show").

Eight projects: UTwente subject1's five expressions as five projects (three photographs each),
nersemble-038 (three views), and two synthetic ones (the LPS scan rendered from its eight
benchmark cameras, and from three of them). Each is built three ways from the same unbuilt copy:
one after the other in this process (``facesynth build``, its compiled kernels on every core),
the same in a process whose thread pools are pinned to one thread (what one batch worker is),
and by ``facesynth batch build`` on a local cluster of 1 and of 2 worker processes. Printed:
each way's wall-clock time, the speed-up against the sequential builds, and whether the
batches wrote the same files (byte for byte; a build record, ``build.json``, but for its stage
times).

Run: ``.venv/bin/python benchmarks/bench_batch.py`` (about 16 minutes on 2 cores)
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from facesynth.batch import WORKER_ENV, batch_build, connect
from facesynth.images import save_image
from facesynth.paths import data_root
from facesynth.project import add_photos, build_project, init_project
from facesynth.project.scan_eval import SCAN_VIEWS
from facesynth.synth.scan import lps_scene


def _times_left_out(doc: Any) -> Any:
    if isinstance(doc, dict):
        return {k: _times_left_out(v) for k, v in doc.items() if k != "seconds"}
    if isinstance(doc, list):
        return [_times_left_out(v) for v in doc]
    return doc


def differences(a: Path, b: Path) -> list[str]:
    """The build's files under ``expressions/`` and ``subject/`` that differ between two copies."""
    out = []
    for top in ("expressions", "subject"):
        names_a = {
            p.relative_to(a) for p in (a / top).rglob("*") if p.is_file() and not p.name.startswith(".")
        }
        names_b = {
            p.relative_to(b) for p in (b / top).rglob("*") if p.is_file() and not p.name.startswith(".")
        }
        out += [f"only in one: {n}" for n in sorted(names_a ^ names_b)]
        for rel in sorted(names_a & names_b):
            fa, fb = a / rel, b / rel
            if rel.name == "build.json":
                same = _times_left_out(json.loads(fa.read_text())) == _times_left_out(
                    json.loads(fb.read_text())
                )
            else:
                same = fa.read_bytes() == fb.read_bytes()
            if not same:
                out.append(str(rel))
    return out


def make_projects(base: Path) -> list[Path]:
    data = data_root() / "data"
    roots = []
    ut = data / "utwente-3cam" / "subject1"
    for expression in ("neutral", "smile", "tongue-out", "tongue-side", "lips-pressed"):
        root = base / f"ut-{expression}"
        init_project(root, subject=f"ut-{expression}")
        add_photos(root, expression, [ut / expression / f"{v}.jpg" for v in ("left", "middle", "right")])
        roots.append(root)
    root = base / "nersemble-038"
    init_project(root, subject="n038")
    add_photos(root, "neutral", sorted((data / "nersemble-038").glob("view*.png")))
    roots.append(root)
    scene = lps_scene(SCAN_VIEWS)
    renders = base / "renders"
    renders.mkdir()
    files = []
    for k, photo in enumerate(scene.photos):
        f = renders / f"cam{k}.png"
        save_image(f, photo.image)
        files.append(f)
    for label, chosen in (("lps-8", files), ("lps-3", [files[1], files[2], files[3]])):
        root = base / label
        init_project(root, subject=label)
        add_photos(root, "neutral", chosen)
        roots.append(root)
    return roots


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp)
        fresh = make_projects(base / "fresh")
        print(f"{len(fresh)} projects: {', '.join(p.name for p in fresh)}")
        sequential = base / "sequential"
        shutil.copytree(base / "fresh", sequential)
        t0 = time.perf_counter()
        for p in fresh:
            one = build_project(sequential / p.name)
            if not one.ok:
                print(f"  {p.name}: failed: {one.failed}")
        t_seq = time.perf_counter() - t0
        print(f"sequential builds (facesynth build, one after the other): {t_seq:.1f} s")
        pinned = base / "sequential-1-thread"
        shutil.copytree(base / "fresh", pinned)
        script = (
            "import sys\nfrom facesynth.project import build_project\n"
            "for root in sys.argv[1:]:\n    assert build_project(root).ok, root\n"
        )
        t0 = time.perf_counter()
        subprocess.run(
            [sys.executable, "-c", script, *(str(pinned / p.name) for p in fresh)],
            env={**os.environ, **WORKER_ENV}, check=True, capture_output=True,
        )  # fmt: skip
        t_one = time.perf_counter() - t0
        print(
            f"the same, one thread (BLAS, OpenMP, numba pinned, as in a batch worker): {t_one:.1f} s "
            f"({t_seq / t_one:.2f}x)"
        )
        for workers in (1, 2):
            copy = base / f"batch-{workers}"
            shutil.copytree(base / "fresh", copy)
            t0 = time.perf_counter()
            with connect(workers=workers) as client:
                started = time.perf_counter() - t0
                report = batch_build([copy / p.name for p in fresh], client)
            t_batch = time.perf_counter() - t0
            differ = [f"{p.name}/{d}" for p in fresh for d in differences(sequential / p.name, copy / p.name)]
            built = sum(r.ok for r in report.projects)
            print(
                f"batch on a local cluster of {workers} worker(s): {t_batch:.1f} s (the cluster's start "
                f"{started:.1f} s), {built}/{len(fresh)} built, {t_seq / t_batch:.2f}x the sequential "
                f"builds' speed, {t_one / t_batch:.2f}x the one-thread builds'; files that differ from "
                f"the sequential builds': {len(differ)}" + (f" ({', '.join(differ[:5])})" if differ else "")
            )


if __name__ == "__main__":
    main()
