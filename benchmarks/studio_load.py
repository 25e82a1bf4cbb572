"""The studio under load (issue 14): 200 concurrent GETs, on a cold cache and then a warm one.

A project with a synthetic subject (8 expressions in the template's topology, 1024-pixel
textures) is served by uvicorn in this process; ``--clients`` threads each GET one of the heavy
routes at once: the subject's geometry (seam-split topology, 8 expression position buffers, two
lighter levels of detail: the payload whose concurrent cold computation used to fail), the
template's geometry and the project document. Printed per round: median and p95 latency,
errors, and the process's peak resident memory (``ru_maxrss``) after it. The reference is the
same requests made one after another on a fresh server (the single-threaded time per request).

Run: ``.venv/bin/python benchmarks/studio_load.py [--clients 200]``
"""

from __future__ import annotations

import argparse
import resource
import statistics
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import httpx2
from tests.studio.browser import AUTH, serve

from facesynth.expression import synthetic_subject
from facesynth.expression.io import save_subject
from facesynth.project import init_project
from facesynth.template import load_template

ROUTES = ("api/subject/geometry", "api/template/geometry", "api/project")


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _round(url: str, clients: int) -> tuple[list[float], int, dict[str, set[int]]]:
    """(latencies in s, errors, route -> distinct payload sizes) of ``clients`` concurrent GETs."""

    def get(k: int) -> tuple[float, int, str, int]:
        route = ROUTES[k % len(ROUTES)]
        t0 = time.perf_counter()
        try:
            r = httpx2.get(f"{url}{route}", headers=AUTH, timeout=600)
            return time.perf_counter() - t0, r.status_code, route, len(r.content)
        except Exception:
            return time.perf_counter() - t0, -1, route, -1

    with ThreadPoolExecutor(clients) as pool:
        results = list(pool.map(get, range(clients)))
    sizes: dict[str, set[int]] = {}
    for _, _, route, size in results:
        sizes.setdefault(route, set()).add(size)
    return [r[0] for r in results], sum(1 for r in results if r[1] != 200), sizes


def _describe(label: str, lat: list[float], errors: int, sizes: dict[str, set[int]]) -> None:
    lat_ms = sorted(x * 1e3 for x in lat)
    p95 = lat_ms[min(len(lat_ms) - 1, round(0.95 * (len(lat_ms) - 1)))]
    alike = all(len(s) == 1 for s in sizes.values())
    print(
        f"{label:>6}: {len(lat)} GETs, median {statistics.median(lat_ms):7.0f} ms, p95 {p95:7.0f} ms, "
        f"max {lat_ms[-1]:7.0f} ms, errors {errors}, answers per route identical: {alike}, "
        f"peak RSS {_peak_mb():.0f} MB"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--clients", type=int, default=200)
    args = parser.parse_args()
    template = load_template()
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "load"
        init_project(root, subject="synthetic")
        subject = synthetic_subject(8, template=template, textures=True, texture_size=1024)
        save_subject(root / "subject", subject, template)
        print(f"before serving: peak RSS {_peak_mb():.0f} MB")
        with serve(root) as url:
            t0 = time.perf_counter()
            single = [httpx2.get(f"{url}{r}", headers=AUTH, timeout=600) for r in ROUTES]
            cold_single = time.perf_counter() - t0
            t0 = time.perf_counter()
            for r in ROUTES:
                httpx2.get(f"{url}{r}", headers=AUTH, timeout=600)
            warm_single = time.perf_counter() - t0
            assert all(s.status_code == 200 for s in single)
        print(
            f"reference, one request at a time on a fresh server: cold {cold_single * 1e3:.0f} ms "
            f"for the {len(ROUTES)} routes, warm {warm_single * 1e3:.0f} ms"
        )
        with serve(root) as url:
            for label in ("cold", "warm"):
                lat, errors, sizes = _round(url, args.clients)
                _describe(label, lat, errors, sizes)
                reference = {r: {len(s.content)} for r, s in zip(ROUTES, single, strict=True)}
                if sizes != reference:
                    print(
                        f"        payload sizes differ from the single-threaded ones: {sizes} vs {reference}"
                    )


if __name__ == "__main__":
    main()
