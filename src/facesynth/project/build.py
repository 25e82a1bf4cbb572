"""``facesynth build``: photographs to a textured Subject, every stage inspectable and resumable.

Per expression, in order (each writes DESIGN.md's formats into ``PROJECT/expressions/EXPR/``):

1. **landmarks** -> ``annotations.json`` (+ ``landmarks.json``: raw detections and match
   scores). Automatic (:mod:`facesynth.landmarks`) unless the folder already holds an
   ``annotations.json`` the build did not write: a user's (hand-made or corrected) annotations
   are used as given and never overwritten. With a calibration the photographs are undistorted
   first (``undistorted/VIEW.png``) and the annotations refer to those.
2. **pose** (§2.1) -> ``cameras.json``; marks reprojecting far worse than the rest are dropped
   and the pose recovered again (detected landmarks have outliers).
3. **fit** (§2.2–2.3) -> ``mesh.obj`` (template topology).
4. **texture** (§3) -> ``texture.png`` (skin) and ``texture_MATERIAL.png`` (eyes, teeth, ...),
   ``mesh.mtl`` naming them.

Then every built expression goes into ``PROJECT/subject/`` (``facesynth/subject@1``), which the
``blend`` and ``animate`` commands take.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from facesynth.errors import FacesynthError, InsufficientDataError, ProjectError
from facesynth.expression.align import align_subject
from facesynth.expression.io import save_subject
from facesynth.expression.model import Expression, Subject
from facesynth.images import load_image
from facesynth.project.layout import ExpressionFolder
from facesynth.project.model import ExpressionEntry, Project, load_project
from facesynth.project.stages import Builder, BuildLog, StagePlan
from facesynth.project.state import BuildState, file_digest
from facesynth.template import Template, load_template

__all__ = ["STAGES", "BuildReport", "StageOutcome", "build_project", "write_subject"]

STAGES = ("landmarks", "pose", "fit", "texture")


@dataclass(frozen=True)
class StageOutcome:
    """One stage of one expression: ``status`` is ``"done"``, ``"up to date"``, ``"kept"``
    (a user's annotations) or ``"failed"``; ``message`` says what it found or why it failed."""

    expression: str
    stage: str
    status: str
    seconds: float
    message: str = ""
    warnings: tuple[str, ...] = ()
    figures: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class BuildReport:
    """What a build did. ``failed`` maps each expression that could not be built to why."""

    outcomes: tuple[StageOutcome, ...]
    failed: Mapping[str, str]
    subject_dir: Path | None
    seconds: float

    @property
    def ok(self) -> bool:
        return not self.failed

    @property
    def warnings(self) -> dict[str, list[str]]:
        """Expression -> what the build's consistency checks found (``stage: message``)."""
        out: dict[str, list[str]] = {}
        for o in self.outcomes:
            for w in o.warnings:
                out.setdefault(o.expression, []).append(f"{o.stage}: {w}")
        return out


def _user_annotated(project: Project) -> list[str]:
    """Expressions whose ``annotations.json`` the build did not write (made or edited by hand)."""
    out = []
    for name in project.expressions:
        folder = project.folder(name)
        if folder.annotations.is_file() and not folder.state().is_generated(folder.annotations.name):
            out.append(name)
    return out


def _check_expression(project: Project, entry: ExpressionEntry) -> None:
    if len(entry.photos) < 2:
        raise InsufficientDataError(
            f"expression {entry.name!r} has {len(entry.photos)} photograph(s); building a model needs at "
            "least 2 views of it (add more with facesynth add), or use facesynth locate for a single "
            "photograph of an expression already built"
        )
    for photo in entry.photos.values():
        if not project.photo_path(photo).is_file():
            raise ProjectError(
                f"expression {entry.name!r}: photograph {photo.path} is missing from the project"
            )


def build_project(
    root: str | Path,
    *,
    only: Sequence[str] | None = None,
    echo: Callable[[str], None] | None = None,
    progress: bool = False,
    template: Template | None = None,
    until: str = "texture",
    subject: bool = True,
    after_pose: bool = False,
) -> BuildReport:
    """Build every expression of a project (or those in ``only``), then its Subject.

    ``until`` stops each expression after that stage (``"landmarks"``, ``"pose"``, ``"fit"``;
    default all four), e.g. to look at the landmarks before the rest runs. ``subject=False``
    leaves ``PROJECT/subject/`` alone (:func:`write_subject` writes it): a batch builds a
    project's expressions as separate tasks and its subject once, after them
    (:mod:`facesynth.batch`). ``after_pose=True``, where the expressions share their cameras:
    the session's joint pose was run by another call (a batch's pose task), so only each
    expression's fit and texture run, its recorded pose used as it is (an expression without
    one fails); concurrent calls for different expressions then never write each other's
    files. Ignored for ``per-photo`` cameras.

    Stages already done with the same inputs are skipped; an expression that fails is reported
    in :attr:`BuildReport.failed` with the reason and the others still build. Nothing already
    saved is lost: each file is replaced atomically, user-made annotations are never
    overwritten.
    """
    if until not in STAGES:
        raise ProjectError(f"until: expected one of {STAGES}, got {until!r}")
    last = STAGES.index(until)
    start = time.perf_counter()
    project = load_project(root)
    names = list(project.expressions) if not only else list(only)
    for n in names:
        project.require(n)
    if not names:
        raise ProjectError(
            f"{project.root}: the project has no expressions yet (add photographs with facesynth add)"
        )
    tmpl = load_template() if template is None else template
    project.files.expressions.mkdir(parents=True, exist_ok=True)
    if progress and echo is not None:
        from tqdm import tqdm as _tqdm

        echo = _tqdm.write  # lines go above the progress bar, not through it

    log = BuildLog(project.files.build_log, echo)
    builder = Builder(project, log, tmpl)
    annotated = _user_annotated(project)
    if annotated:
        builder.transfer_source = project.neutral if project.neutral in annotated else annotated[0]
        log(
            f"annotations by hand: {', '.join(annotated)}; the others start from "
            f"{builder.transfer_source!r}'s (§5)"
        )
    source_digest = (
        file_digest(project.folder(builder.transfer_source).annotations) if builder.transfer_source else None
    )
    outcomes: list[StageOutcome] = []
    failed: dict[str, str] = {}
    bar = None
    if progress:
        import sys

        from tqdm import tqdm

        bar = tqdm(total=len(names) * (last + 1), desc="build", unit="stage", file=sys.stderr, leave=False)
    log(f"build of {project.subject!r}: {', '.join(names)}")
    plans: dict[str, list[StagePlan]] = {}

    def run(name: str, first: int, stop: int) -> None:
        """Stages ``first`` .. ``stop - 1`` of expression ``name``; a failure is recorded."""
        if name in failed:
            return
        entry = project.expressions[name]
        folder = project.folder(name)
        state = folder.state()
        try:
            if name not in plans:
                folder.root.mkdir(parents=True, exist_ok=True)
                _check_expression(project, entry)
                transferring = builder.transfer_source is not None and name not in annotated
                plans[name] = builder.plan(
                    entry, folder, source_digest=source_digest if transferring else None
                )
            for step in plans[name][first:stop]:
                keep = step.name == "landmarks" and name in annotated
                _run_stage(step, name, entry, folder, state, log, outcomes, keep, builder)
                if bar is not None:
                    bar.update()
            state.set_photos(builder.photo_usage(entry, folder))
        except FacesynthError as exc:
            failed[name] = str(exc)
            log(f"{name}: FAILED: {exc}")
            outcomes.append(StageOutcome(name, "build", "failed", 0.0, str(exc)))

    if project.settings.camera_model == "per-photo" or last < STAGES.index("pose"):
        for name in names:
            run(name, 0, last + 1)
    elif after_pose:
        for name in names:
            if "pose" not in project.folder(name).state().stages:
                failed[name] = "pose: no cameras recorded for it (the session's pose left it out or failed)"
                log(f"{name}: FAILED: {failed[name]}")
                outcomes.append(StageOutcome(name, "build", "failed", 0.0, failed[name]))
                continue
            run(name, STAGES.index("pose") + 1, last + 1)
    else:
        # The cameras are the session's: every expression's marks first, then one joint pose.
        pose = STAGES.index("pose")
        for name in names:
            run(name, 0, pose)
        # Expressions not being built but already marked take part too (their cameras are the
        # session's as well): ``--only smile`` must not shrink the session to one expression.
        others = [
            n for n in project.expressions if n not in names and project.folder(n).annotations.is_file()
        ]
        taking_part = {n for n in names if n not in failed} | set(others)
        session = [n for n in project.expressions if n in taking_part]  # one order, one digest
        _run_session_pose(builder, project, session, log, outcomes, failed, set(others))
        if bar is not None:
            bar.update(len(names))
        for name in names:
            run(name, pose + 1, last + 1)
    if bar is not None:
        bar.close()
    subject_dir = _write_subject(project, tmpl, log) if subject else None
    elapsed = time.perf_counter() - start
    log(f"build finished in {elapsed:.1f} s" + (f"; failed: {sorted(failed)}" if failed else ""))
    return BuildReport(tuple(outcomes), failed, subject_dir, elapsed)


def _run_stage(
    step: StagePlan,
    name: str,
    entry: ExpressionEntry,
    folder: ExpressionFolder,
    state: BuildState,
    log: BuildLog,
    outcomes: list[StageOutcome],
    user_annotations: bool,
    builder: Builder,
) -> None:
    stage = step.name
    inputs = step.inputs()  # digested now: after the stages before it have written their files
    if stage == "landmarks" and user_annotations:
        msg = f"using {folder.annotations.name} as given (not written by the build; it is never overwritten)"
        state.forget("landmarks")
        outcomes.append(StageOutcome(name, stage, "kept", 0.0, msg))
        log(f"{name}/{stage}: {msg}")
        return
    if state.up_to_date(stage, inputs):
        record = state.stages.get(stage) or {}
        kept = tuple(str(w) for w in record.get("warnings", []))
        raw = record.get("figures")
        figures: dict[str, Any] = raw if isinstance(raw, dict) else {}
        outcomes.append(StageOutcome(name, stage, "up to date", 0.0, warnings=kept, figures=figures))
        log(f"{name}/{stage}: up to date")
        for w in kept:
            log(f"{name}/{stage}: WARNING: {w}")
        return
    t0 = time.perf_counter()
    builder.take_findings()  # nothing left over from a stage that failed
    try:
        msg = step.run(entry, folder)
    except FacesynthError as exc:
        state.forget(stage)
        raise type(exc)(f"{stage}: {exc}") from exc
    found, figures = builder.take_findings()
    warnings = tuple(found)
    dt = time.perf_counter() - t0
    files = step.outputs() if callable(step.outputs) else list(step.outputs)
    info: dict[str, object] = {"seconds": round(dt, 2), "summary": msg}
    if figures:
        info["figures"] = figures
    if warnings:
        info["warnings"] = list(warnings)
    state.record(stage, inputs, files, info)
    outcomes.append(StageOutcome(name, stage, "done", dt, msg, warnings, figures))
    log(f"{name}/{stage}: {msg} ({dt:.1f} s)")
    for w in warnings:
        log(f"{name}/{stage}: WARNING: {w}")


def _run_session_pose(
    builder: Builder,
    project: Project,
    names: Sequence[str],
    log: BuildLog,
    outcomes: list[StageOutcome],
    failed: dict[str, str],
    others: set[str],
) -> None:
    """The pose stage of ``names`` together (``settings.camera_model`` shared): up to date only
    when every one of them is, with the same inputs (any expression's marks change all the
    cameras). ``others``: those among ``names`` not being built, whose failure is only logged."""
    if not names:
        return
    entries = {n: project.expressions[n] for n in names}
    inputs = builder.session_inputs(entries)
    states = {n: project.folder(n).state() for n in names}
    if all(state.up_to_date("pose", inputs) for state in states.values()):
        for n in names:
            outcomes.append(StageOutcome(n, "pose", "up to date", 0.0))
            log(f"{n}/pose: up to date")
        return
    t0 = time.perf_counter()
    for state in states.values():
        state.forget("pose")  # a crash below must not leave an old record passing for the new cameras
    session = builder.session_pose(entries)
    dt = time.perf_counter() - t0
    for n in names:
        folder = project.folder(n)
        if n in session.failed and n in others:
            log(f"{n}: left out of the session's cameras: {session.failed[n]}")
            continue
        if n in session.failed:
            failed[n] = session.failed[n]
            log(f"{n}: FAILED: {session.failed[n]}")
            outcomes.append(StageOutcome(n, "build", "failed", 0.0, session.failed[n]))
            continue
        msg = session.summaries[n]
        figures = dict(session.figures.get(n, {}))
        info: dict[str, Any] = {"seconds": round(dt, 2), "summary": msg}
        if figures:
            info["figures"] = figures
        states[n].record("pose", inputs, [folder.cameras.name], info)
        outcomes.append(StageOutcome(n, "pose", "done", dt, msg, figures=figures))
        log(f"{n}/pose: {msg} ({dt:.1f} s for the session)")


def write_subject(
    root: str | Path, *, echo: Callable[[str], None] | None = None, template: Template | None = None
) -> Path | None:
    """Write ``PROJECT/subject/`` from every expression built so far (what
    :func:`build_project` does at its end); None when the neutral is not built yet."""
    project = load_project(root)
    log = BuildLog(project.files.build_log, echo)
    return _write_subject(project, load_template() if template is None else template, log)


def _write_subject(project: Project, template: Template, log: BuildLog) -> Path | None:
    """Gather every expression whose texture stage is recorded into ``PROJECT/subject/``
    (:func:`facesynth.expression.io.save_subject`; the build's textures are copied as they are)."""
    built = []
    for name in project.expressions:
        folder = project.folder(name)
        if "texture" in folder.state().stages and folder.mesh.is_file():
            built.append(name)
    if project.neutral not in built:
        log(f"subject: not written (the neutral {project.neutral!r} is not built yet)")
        return None
    expressions = {}
    sources = {}
    for name in built:
        folder = project.folder(name)
        sources[name] = folder.texture_files()
        expressions[name] = Expression(
            name,
            folder.read_vertices(),
            {material: load_image(path) for material, path in sources[name].items()},
            cameras=folder.load_cameras(),
        )
    out = project.files.subject
    # Each expression was fitted on its own: made expressions of the neutral (aligned on the
    # steady skin, the rest of the head and the eyeballs the neutral's) so that a morph target
    # or a blend moves only what the expression moves.
    subject, aligned = align_subject(Subject(project.subject, expressions, project.neutral), template)
    for name, r in aligned.items():
        log(
            f"subject: {name} aligned to {project.neutral} (turned {r.rotation_deg:.1f} deg, "
            f"moved {np.linalg.norm(r.t) * 10:.1f} mm, scaled {r.scale:.3f}; the faces "
            f"{r.rms_cm * 10:.1f} mm RMS apart beyond what the template's expression shapes "
            f"explain; {r.unseen or 0} skin vertices no photograph saw held to {project.neutral})"
        )
    save_subject(out, subject, template, texture_sources=sources)
    log(f"subject: {len(built)} expression(s) in {out}")
    return out
