"""Long stages off the request thread: one job (a build or an export) at a time per project, its
log kept for clients."""

from __future__ import annotations

import threading
import time
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from facesynth.project.build import STAGES

__all__ = ["Job", "JobRunner"]


@dataclass
class Job:
    """A running or finished job. ``kind``: ``"build"`` or an export (``"video"``, ``"glb"``);
    ``lines``: its log so far; ``status``: ``"running"``, ``"done"`` or ``"failed"``; ``failed``:
    expression -> why (as the build reports it); ``result``: what an export wrote."""

    id: str
    only: tuple[str, ...] = ()
    until: str = STAGES[-1]
    kind: str = "build"
    result: dict[str, object] = field(default_factory=dict)
    status: str = "running"
    lines: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)
    started: float = field(default_factory=time.time)
    finished: float | None = None

    def to_json(self, since: int = 0) -> dict[str, object]:
        return {
            "id": self.id,
            "kind": self.kind,
            "result": dict(self.result),
            "only": list(self.only),
            "until": self.until,
            "status": self.status,
            "lines": self.lines[since:],
            "next": len(self.lines),
            "failed": dict(self.failed),
            "seconds": round((self.finished or time.time()) - self.started, 2),
        }


class JobRunner:
    """Runs builds in a background thread, one at a time (a second start while one runs is
    refused: the stages write the same files)."""

    def __init__(self, root: Path, build: Callable[..., object] | None = None) -> None:
        from facesynth.project import build_project

        self.root = root
        self._build = build or build_project
        self._lock = threading.Lock()
        self.jobs: dict[str, Job] = {}
        self._current: Job | None = None

    @property
    def busy(self) -> bool:
        return self._current is not None and self._current.status == "running"

    def start(self, only: Sequence[str] = (), until: str = STAGES[-1]) -> Job | None:
        """A new build job (the stages up to ``until``), or None when a job is already running."""

        def build(job: Job) -> None:
            report = self._build(
                self.root, only=list(job.only) or None, echo=job.lines.append, until=job.until
            )
            job.failed = dict(getattr(report, "failed", {}))

        return self._start(Job(id=uuid.uuid4().hex[:12], only=tuple(only), until=until), build)

    def start_task(self, kind: str, run: Callable[[Job], dict[str, object]]) -> Job | None:
        """A new job running ``run(job)`` (which logs to ``job.lines`` and returns the job's
        result), or None when a job is already running."""

        def task(job: Job) -> None:
            job.result = run(job)

        return self._start(Job(id=uuid.uuid4().hex[:12], kind=kind), task)

    def _start(self, job: Job, body: Callable[[Job], None]) -> Job | None:
        with self._lock:
            if self.busy:
                return None
            self.jobs[job.id] = job
            self._current = job
        threading.Thread(target=self._run, args=(job, body), daemon=True, name=f"{job.kind}-{job.id}").start()
        return job

    def _run(self, job: Job, body: Callable[[Job], None]) -> None:
        from facesynth.errors import FacesynthError

        try:
            body(job)
            job.status = "failed" if job.failed else "done"
        except FacesynthError as exc:
            job.lines.append(f"error: {exc}")
            job.status = "failed"
        except Exception as exc:  # a bug: keep the server alive and say what happened
            job.lines.append(f"internal error: {type(exc).__name__}: {exc}")
            job.status = "failed"
        finally:
            job.finished = time.time()

    def wait(self, job_id: str, timeout: float = 600.0) -> Job:
        """Block until the job ends (for tests and scripts)."""
        job = self.jobs[job_id]
        end = time.time() + timeout
        while job.status == "running" and time.time() < end:
            time.sleep(0.05)
        return job
