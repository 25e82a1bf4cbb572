"""``facesynth rig``: the person's rig from a built project's subject (:mod:`facesynth.rig`),
written into the project's rig folder."""

from __future__ import annotations

import os
import time
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from facesynth.errors import ProjectError
from facesynth.expression.io import has_subject, load_subject
from facesynth.project.model import load_project
from facesynth.rig import RigBuild, build_rig, save_rig
from facesynth.template import load_template

__all__ = ["RigReport", "rig_project"]


@dataclass(frozen=True)
class RigReport:
    """What ``facesynth rig`` made.

    Attributes:
        path: the rig's ``rig.json``.
        built: the rig and its correction.
        seconds: the time it took.
    """

    path: Path
    built: RigBuild
    seconds: float

    def document(self) -> dict[str, Any]:
        """The report as JSON (``facesynth/rig-report@1``)."""
        c = self.built.correction
        return {
            "format": "facesynth/rig-report@1",
            "rig": str(self.path),
            "shapes": len(self.built.rig.names),
            "corrected": c is not None,
            "assigned": dict(self.built.assigned),
            "captured": {
                k: {n: round(w, 4) for n, w in sorted(v.items(), key=lambda x: -x[1]) if w >= 0.01}
                for k, v in self.built.rig.captured.items()
            },
            "error_before_mm": {k: round(v, 4) for k, v in (c.error_before_mm if c else {}).items()},
            "error_after_mm": {k: round(v, 4) for k, v in (c.error_after_mm if c else {}).items()},
            "seconds": round(self.seconds, 2),
        }


def rig_project(
    root: str | os.PathLike[str], *, correct: bool = True, assign: Mapping[str, str] | None = None
) -> RigReport:
    """Build the rig of the project at ``root`` from its subject (``facesynth build`` writes
    it) and save it in the project's rig folder.

    Raises:
        ProjectError: no project, or no subject built yet.
    """
    t0 = time.perf_counter()
    project = load_project(root)
    folder = project.files.subject
    if not has_subject(folder):
        raise ProjectError(f"{project.root}: no subject built yet (run facesynth build first)")
    subject = load_subject(folder)
    built = build_rig(load_template(), subject, correct=correct, assign=assign)
    c = built.correction
    report = {
        "neutral": subject.neutral,
        "assigned": dict(built.assigned),
        "error_before_mm": dict(c.error_before_mm) if c else {},
        "error_after_mm": dict(c.error_after_mm) if c else {},
    }
    path = save_rig(project.files.rig, built.rig, report)
    return RigReport(path=path, built=built, seconds=time.perf_counter() - t0)
