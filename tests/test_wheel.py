"""The package alone: a wheel built from this tree, installed into a fresh virtual environment,
gives a working ``facesynth``: its version, the template fetched from a local copy, a demo
subject, and the studio serving its built front end (issue 15)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
import urllib.request
import zipfile
from pathlib import Path

import pytest

import facesynth
from facesynth.paths import data_root

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parents[1]


def _run(args: list[str], env: dict[str, str], cwd: Path, timeout: float = 600) -> str:
    out = subprocess.run(args, env=env, cwd=cwd, capture_output=True, text=True, timeout=timeout)
    assert out.returncode == 0, f"{args}: {out.stdout[-2000:]}\n{out.stderr[-2000:]}"
    return out.stdout


def test_the_wheel_alone_works(tmp_path: Path) -> None:
    template_copy = data_root() / "assets" / "ict-facekit"
    env = {k: v for k, v in os.environ.items() if k not in ("FACESYNTH_SHARED", "PYTHONPATH", "VIRTUAL_ENV")}
    # Nothing of this checkout's: no data root, a fresh home for the template and the caches.
    env |= {"XDG_DATA_HOME": str(tmp_path / "data"), "XDG_CACHE_HOME": str(tmp_path / "cache")}
    env.pop("FACESYNTH_CACHE", None)
    dist = tmp_path / "dist"
    _run(
        [sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "-w", str(dist), str(REPO)],
        env,
        tmp_path,
    )
    (wheel,) = dist.glob("facesynth-*.whl")
    with zipfile.ZipFile(wheel) as archive:
        names = archive.namelist()
    assert "facesynth/studio/static/index.html" in names, "build the front end first (scripts/setup.sh)"
    assert any(n.startswith("facesynth/studio/static/assets/") for n in names)
    assert "facesynth/export/viewer/facesynth-gltf.js" in names
    assert not any("node_modules" in n for n in names)

    venv = tmp_path / "venv"
    _run([sys.executable, "-m", "venv", str(venv)], env, tmp_path)
    py = venv / "bin" / "python"
    # The lock's versions (pip's cache serves them): what CI tests, from the wheel and PyPI alone.
    _run(
        [str(py), "-m", "pip", "install", "--quiet", "-c", str(REPO / "constraints.txt"), str(wheel)],
        env,
        tmp_path,
        1200,
    )
    fs = str(venv / "bin" / "facesynth")
    assert _run([fs, "--version"], env, tmp_path).strip().endswith(facesynth.__version__)

    missing = subprocess.run(
        [fs, "demo-subject", "-o", str(tmp_path / "s0")],
        env=env,
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert missing.returncode != 0
    assert "facesynth template fetch" in missing.stderr + missing.stdout

    _run([fs, "template", "fetch", "--from", str(template_copy)], env, tmp_path)
    assert (
        tmp_path / "data" / "facesynth" / "ict-facekit" / "FaceXModel" / "generic_neutral_mesh.obj"
    ).is_file()
    _run([fs, "demo-subject", "-o", str(tmp_path / "subject"), "--texture-size", "128"], env, tmp_path)
    assert (tmp_path / "subject" / "subject.json").is_file()

    _run([fs, "init", str(tmp_path / "me")], env, tmp_path)
    server = subprocess.Popen(
        [fs, "studio", str(tmp_path / "me"), "--no-browser"],
        env=env,
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        assert server.stdout is not None
        line = server.stdout.readline()
        found = re.search(r"(http://127\.0\.0\.1:\d+/)\?token=(\S+)", line)
        assert found, line
        base, token = found.groups()
        page = ""
        end = time.time() + 60
        while time.time() < end:
            try:
                request = urllib.request.Request(base, headers={"X-Facesynth-Token": token})
                with urllib.request.urlopen(request, timeout=10) as response:
                    page = response.read().decode()
                break
            except OSError:
                time.sleep(0.5)
        assert "front end is not built" not in page
        script = re.search(r'src="(/assets/[^"]+\.js)"', page)
        assert script, page[:500]
        request = urllib.request.Request(
            base.rstrip("/") + script.group(1), headers={"X-Facesynth-Token": token}
        )
        with urllib.request.urlopen(request, timeout=10) as response:
            assert len(response.read()) > 10000
    finally:
        server.terminate()
        server.wait(timeout=30)
        if server.stdout is not None:
            server.stdout.close()
