"""``facesynth batch build``: many projects' builds as one Dask graph (beyond the paper; issue 17).

Each expression's chain (landmarks -> pose -> fit -> texture) is a task running the very stage
functions of ``facesynth build`` (:func:`facesynth.project.build_project` on that expression
alone), so a batch writes what the per-project builds write and resumes the same way (a stage
whose inputs did not change is up to date). Where a project's expressions share their cameras
(``settings.camera_model`` ``same-intrinsics`` or ``fixed-rig``) the graph is every
expression's landmarks, then the session's joint pose (one task), then each expression's fit
and texture; a project's subject is written by one task after all its expressions.

A task that raises (a bug, a disk full, a project a worker cannot see) fails its project only:
the other projects' tasks go on, and the report says what failed and why. A worker that dies
takes its running task with it; the scheduler runs the task again elsewhere, and since every
file a stage writes is replaced atomically (written beside, then renamed), nothing is left
half-written: the stage that was cut off is simply not recorded as done and runs again.
"""

from __future__ import annotations

import os
import time
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from facesynth.errors import FacesynthError, InputError, ProjectError
from facesynth.project import STAGES, build_project, load_project, write_subject
from facesynth.project.layout import ProjectFiles

if TYPE_CHECKING:
    from distributed import Client, Future

__all__ = ["BatchReport", "ProjectResult", "batch_build"]


@dataclass(frozen=True)
class ProjectResult:
    """One project of a batch.

    Attributes:
        root: the project's folder (absolute).
        expressions: the expressions built (or up to date).
        failed: expression (or ``"project"``, ``"subject"``) -> why it failed.
        subject: ``PROJECT/subject`` when written, else None.
        seconds: the tasks' time on the workers, added up.
    """

    root: Path
    expressions: tuple[str, ...] = ()
    failed: dict[str, str] = field(default_factory=dict)
    subject: Path | None = None
    seconds: float = 0.0

    @property
    def ok(self) -> bool:
        return not self.failed


@dataclass(frozen=True)
class BatchReport:
    """What a batch did: each project's result, in the order given, and the wall-clock time."""

    projects: tuple[ProjectResult, ...]
    seconds: float

    @property
    def ok(self) -> bool:
        return all(p.ok for p in self.projects)


def _worker_address() -> str:
    try:
        from distributed import get_worker

        return str(get_worker().address)
    except (ImportError, ValueError):
        return "this process"


def _visible(root: str) -> None:
    """Fail clearly when this worker cannot read and write the project at ``root``."""
    files = ProjectFiles(Path(root))
    if not files.project_file.is_file() or not os.access(root, os.R_OK | os.W_OK):
        raise ProjectError(
            f"{root}: worker {_worker_address()} cannot read and write this project; a batch's "
            "projects must lie on a path every worker sees the same (a shared file system)"
        )


def _build_task(
    root: str, names: list[str], until: str, *after: object, after_pose: bool = False
) -> dict[str, Any]:
    """Build ``names`` of the project at ``root`` up to ``until`` (``after``: the results of the
    tasks this one waits for: an expression one of them failed is not built again, its reason
    carried on; ``after_pose``: see :func:`build_project`). Returns what failed and the time."""
    _visible(root)
    carried = {
        n: why
        for result in after
        if isinstance(result, dict)
        for n, why in result.get("failed", {}).items()
        if n in names
    }
    todo = [n for n in names if n not in carried]
    if not todo:
        return {"failed": carried, "seconds": 0.0}
    report = build_project(root, only=todo, until=until, subject=False, after_pose=after_pose)
    return {"failed": {**carried, **report.failed}, "seconds": report.seconds}


def _subject_task(root: str, *after: object) -> str | None:
    _visible(root)
    path = write_subject(root)
    return None if path is None else str(path)


@dataclass
class _Plan:
    """One project's tasks: expression -> its last task, and the subject's."""

    root: Path
    names: list[str]
    last: dict[str, Future[Any]] = field(default_factory=dict)
    tasks: list[Future[Any]] = field(default_factory=list)
    subject: Future[Any] | None = None
    failed: dict[str, str] = field(default_factory=dict)


def _submit(client: Client, index: int, root: Path, until: str, write: bool) -> _Plan:
    """Submit one project's graph (or record why it cannot be built)."""
    try:
        project = load_project(root)
    except FacesynthError as exc:
        return _Plan(root, [], failed={"project": str(exc)})
    names = list(project.expressions)
    plan = _Plan(root, names)
    if not names:
        plan.failed["project"] = "the project has no expressions yet (add photographs with facesynth add)"
        return plan
    r = str(root)

    def key(what: str) -> str:
        # Unique across projects, batches and clients (a scheduler may be shared).
        return f"facesynth-{what}-{index}-{uuid.uuid4().hex}"

    shared = project.settings.camera_model != "per-photo" and STAGES.index(until) >= STAGES.index("pose")
    if shared:
        marks = {
            n: client.submit(_build_task, r, [n], "landmarks", key=key(f"landmarks-{n}"), pure=False)
            for n in names
        }
        pose = client.submit(_build_task, r, names, "pose", *marks.values(), key=key("pose"), pure=False)
        plan.tasks += [*marks.values(), pose]
        if until == "pose":
            plan.last = dict.fromkeys(names, pose)
        else:
            for n in names:
                plan.last[n] = client.submit(
                    _build_task, r, [n], until, pose, after_pose=True, key=key(f"build-{n}"), pure=False
                )
    else:
        for n in names:
            plan.last[n] = client.submit(_build_task, r, [n], until, key=key(f"build-{n}"), pure=False)
    plan.tasks += [f for f in plan.last.values() if f not in plan.tasks]
    if write and until == STAGES[-1]:
        plan.subject = client.submit(_subject_task, r, *plan.last.values(), key=key("subject"), pure=False)
        plan.tasks.append(plan.subject)
    return plan


def _reason(future: Future[Any]) -> str:
    """Why a task did not finish: its exception, or that it was cancelled (the scheduler or
    the client went away)."""
    if future.status == "error":
        exc = future.exception()
        return f"{type(exc).__name__}: {exc}"
    return f"the task was {future.status} (the scheduler or the client went away?)"


def _result(plan: _Plan) -> ProjectResult:
    failed = dict(plan.failed)
    seconds = 0.0
    for task in dict.fromkeys(plan.tasks):
        if task.status == "finished":
            out = task.result()
            if isinstance(out, dict):
                seconds += float(out.get("seconds", 0.0))
    for name, task in plan.last.items():
        if task.status != "finished":
            failed.setdefault(name, _reason(task))
            continue
        why = task.result()["failed"].get(name)
        if why is not None:
            failed[name] = why
    subject = None
    if plan.subject is not None:
        if plan.subject.status == "finished":
            written = plan.subject.result()
            subject = None if written is None else Path(written)
        elif all(t.status == "finished" for t in plan.last.values()):
            # Its own failure (a dependency's is reported with its expression).
            failed["subject"] = _reason(plan.subject)
    built = tuple(n for n in plan.names if n not in failed)
    return ProjectResult(plan.root, built, failed, subject, seconds)


def batch_build(
    roots: Sequence[str | os.PathLike[str]],
    client: Client,
    *,
    until: str = "texture",
    subject: bool = True,
    progress: Callable[[int, int], None] | None = None,
) -> BatchReport:
    """Build every project in ``roots`` on ``client``'s cluster (:func:`facesynth.batch.connect`):
    every expression to ``until`` (a stage of :data:`facesynth.project.STAGES`), then, after the
    last stage, each project's subject (unless ``subject`` is False). ``progress(done, total)``
    is called as tasks finish. One project's failure does not stop the others.

    Raises:
        InputError: no projects, a project given twice, or an unknown stage.
    """
    from distributed import as_completed

    if until not in STAGES:
        raise InputError(f"until: expected one of {', '.join(STAGES)}, got {until!r}")
    paths = [Path(r).resolve() for r in roots]
    if not paths:
        raise InputError("projects: expected one or more project folders")
    if len(set(paths)) != len(paths):
        raise InputError("projects: a project is given twice (its tasks would write the same files)")
    start = time.perf_counter()
    plans = [_submit(client, i, p, until, subject) for i, p in enumerate(paths)]
    tasks = [t for plan in plans for t in dict.fromkeys(plan.tasks)]
    if progress is not None:
        progress(0, len(tasks))
    for done, _ in enumerate(as_completed(tasks), start=1):
        if progress is not None:
            progress(done, len(tasks))
    results = tuple(_result(plan) for plan in plans)
    return BatchReport(results, time.perf_counter() - start)
