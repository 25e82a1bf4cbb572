"""``facesynth batch build`` on Dask: the same files as ``facesynth build``, failures kept to
their project, a worker lost mid-build, a cluster started by hand (issue 17)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from facesynth.batch import WORKER_ENV, BatchReport, batch_build, connect
from facesynth.batch.build import _visible
from facesynth.cli.app import main
from facesynth.errors import InputError, ProjectError
from facesynth.project import build_project

from .conftest import UT, assert_same_outputs, copy_project, make_project

# What a build up to the fit writes in an expression's folder (compared byte for byte).
FIT_FILES = ("annotations.json", "landmarks.json", "cameras.json", "mesh.obj")


@pytest.fixture(scope="module")
def fresh(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Unbuilt projects: one expression on its own cameras; three sharing theirs, one of which
    has a photograph that is not an image (it fails, the session goes on without it); and a
    project whose only photograph is bad."""
    base = tmp_path_factory.mktemp("fresh")
    bad = make_project(base / "bad", {"neutral": ("left", "middle")})
    (bad / "photos" / "neutral" / "left.jpg").write_bytes(b"not a photograph")
    shared = make_project(
        base / "shared",
        {"neutral": ("left", "middle"), "smile": ("left", "middle"), "tongue-out": ("left", "middle")},
        "same-intrinsics",
    )
    (shared / "photos" / "tongue-out" / "left.jpg").write_bytes(b"not a photograph")
    return {
        "single": make_project(base / "single", {"neutral": ("left", "middle")}),
        "shared": shared,
        "bad": bad,
    }


@pytest.fixture(scope="module")
def built(fresh: dict[str, Path], tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The same projects built one after the other by ``build_project`` (facesynth build)."""
    base = tmp_path_factory.mktemp("sequential")
    out = {}
    for name in ("single", "shared"):
        out[name] = copy_project(fresh[name], base / name)
        report = build_project(out[name])
        assert set(report.failed) == ({"tongue-out"} if name == "shared" else set())
    return out


def _copies(fresh: dict[str, Path], where: Path) -> dict[str, Path]:
    return {name: copy_project(root, where / name) for name, root in fresh.items()}


@pytest.mark.slow
def test_a_batch_writes_what_the_builds_write(
    fresh: dict[str, Path], built: dict[str, Path], tmp_path: Path
) -> None:
    ours = _copies(fresh, tmp_path)
    missing = tmp_path / "nowhere"
    seen: list[tuple[int, int]] = []
    with connect(workers=2) as client:
        report = batch_build(
            [ours["single"], ours["shared"], ours["bad"], missing],
            client,
            progress=lambda d, n: seen.append((d, n)),
        )
        assert isinstance(report, BatchReport)
        single, shared, bad, nowhere = report.projects
        assert single.ok
        assert shared.expressions == ("neutral", "smile")
        assert "not a readable image" in shared.failed["tongue-out"]
        assert shared.subject == ours["shared"] / "subject"
        for name in ("single", "shared"):
            assert assert_same_outputs(built[name], ours[name]) > 10
        # One project's failure is its own: reported with the reason, the others built.
        assert not report.ok
        assert "not a readable image" in bad.failed["neutral"]
        assert "not a facesynth project" in nowhere.failed["project"]
        assert seen[-1][0] == seen[-1][1] > 5
        # Built again: every stage is up to date, nothing is written.
        mesh = ours["shared"] / "expressions" / "smile" / "mesh.obj"
        before = mesh.stat().st_mtime_ns
        again = batch_build([ours["single"], ours["shared"]], client)
        assert again.projects[0].ok
        assert again.projects[1].expressions == ("neutral", "smile")
        assert mesh.stat().st_mtime_ns == before
        states = json.loads((ours["shared"] / "expressions" / "smile" / "build.json").read_text())
        assert set(states["stages"]) >= {"landmarks", "pose", "fit", "texture"}
    with pytest.raises(InputError, match="twice"):
        batch_build([ours["single"], ours["single"]], client=None)  # type: ignore[arg-type]


@pytest.mark.slow
def test_a_worker_killed_mid_build_costs_a_retry_not_the_batch(
    fresh: dict[str, Path], built: dict[str, Path], tmp_path: Path
) -> None:
    root = copy_project(fresh["single"], tmp_path / "single")
    with connect(workers=2) as client:
        pids = client.run(os.getpid)
        assert set(client.run(lambda: os.environ.get("MALLOC_TRIM_THRESHOLD_")).values()) == {None}
        outcome: dict[str, BatchReport] = {}
        runner = threading.Thread(target=lambda: outcome.update(r=batch_build([root], client, until="fit")))
        runner.start()
        busy: list[str] = []
        deadline = time.monotonic() + 60
        while not busy and time.monotonic() < deadline:
            busy = [w for w, keys in client.processing().items() if keys]
            time.sleep(0.2)
        assert busy, "the build's task never started"
        time.sleep(3.0)  # into the build: the landmarks done, the pose or the fit running
        record = root / "expressions" / "neutral" / "build.json"
        os.kill(pids[busy[0]], signal.SIGKILL)
        done_then = set(json.loads(record.read_text())["stages"]) if record.is_file() else set()
        assert "fit" not in done_then  # killed mid-build
        runner.join(timeout=300)
        assert not runner.is_alive()
        assert pids[busy[0]] not in client.run(os.getpid).values()  # a new worker process took over
    report = outcome["r"]
    assert report.ok, report.projects[0].failed
    for name in FIT_FILES:
        a = built["single"] / "expressions" / "neutral" / name
        assert (root / "expressions" / "neutral" / name).read_bytes() == a.read_bytes(), name


def _dask(*args: str) -> list[str]:
    return [str(Path(sys.executable).with_name("dask")), *args]


@pytest.mark.slow
def test_a_scheduler_and_workers_started_with_dasks_own_commands(
    fresh: dict[str, Path], built: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    ours = _copies({k: fresh[k] for k in ("single", "bad")}, tmp_path)
    file = tmp_path / "scheduler.json"
    # The workers' Dask configuration, as the README says to give it to workers started by hand.
    config = tmp_path / "dask-config"
    config.mkdir()
    (config / "facesynth.yaml").write_text(
        "distributed:\n  nanny:\n    pre-spawn-environ:\n      MALLOC_TRIM_THRESHOLD_: null\n"
    )
    env = {**os.environ, **WORKER_ENV, "DASK_CONFIG": str(config)}
    procs = [
        subprocess.Popen(
            _dask(
                "scheduler",
                "--host",
                "127.0.0.1",
                "--port",
                "0",
                "--no-dashboard",
                "--scheduler-file",
                str(file),
            ),
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
    ]
    try:
        deadline = time.monotonic() + 60
        while not file.is_file() and time.monotonic() < deadline:
            time.sleep(0.2)
        address = json.loads(file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        for _ in range(2):
            procs.append(
                subprocess.Popen(
                    _dask("worker", "--scheduler-file", str(file), "--nthreads", "1", "--no-dashboard"),
                    env=env,
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.DEVNULL,
                )
            )
        with connect(scheduler=address) as client:
            client.wait_for_workers(2, timeout=60)
            # glibc's own memory thresholds in the workers (the README's configuration file).
            assert set(client.run(lambda: os.environ.get("MALLOC_TRIM_THRESHOLD_")).values()) == {None}
        code = main(
            [
                "batch",
                "build",
                "--scheduler",
                address,
                str(ours["single"]),
                str(ours["bad"]),
            ]
        )
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            p.wait(timeout=60)
    out = capsys.readouterr().out
    assert code == 2  # the bad project failed; the table says which
    assert "FAILED" in out
    assert "not a readable image" in out
    assert "1 of 2 project(s) built" in out
    assert assert_same_outputs(built["single"], ours["single"]) > 10


def test_the_command_on_a_local_cluster(
    fresh: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    root = copy_project(fresh["single"], tmp_path / "single")
    assert main(["batch", "build", str(root), "--workers", "1", "--until", "landmarks", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "a local cluster of 1 worker process(es)" in out
    assert "1 of 1 project(s) built" in out
    assert (root / "expressions" / "neutral" / "annotations.json").is_file()
    assert not (root / "expressions" / "neutral" / "cameras.json").exists()  # stopped after the landmarks


def test_a_project_a_worker_cannot_see_and_misuse_are_named(tmp_path: Path) -> None:
    with pytest.raises(ProjectError, match="cannot read and write this project"):
        _visible(str(tmp_path / "elsewhere"))
    with pytest.raises(InputError, match="not both"), connect(workers=2, scheduler="tcp://127.0.0.1:1"):
        pass
    with pytest.raises(InputError, match="workers"), connect(workers=0):
        pass
    with (
        pytest.raises(InputError, match="no Dask scheduler answers"),
        connect(scheduler="tcp://127.0.0.1:1", timeout_s=2.0),
    ):
        pass
    assert UT.is_dir()
