"""The personal rig (issue 16, "Captured expressions reproduced"): how closely the person's rig
makes each of their captured expressions, before and after the example-based correction.

UTwente ``subject1`` built as the demo builds it (five expressions from three photographs each,
one camera rig), or a project you name with ``--project``. For each captured expression (the
subject's, aligned to its neutral): the mean vertex distance over the narrow face between the
expression and the rig's best reproduction of it (bounded least-squares weights), for

- ``naive``: the neutral plus the generic shapes' displacements (no transfer),
- ``transferred``: deformation transfer of every ICT shape onto the neutral,
- ``corrected``: that rig corrected by all the captured expressions (in-sample),
- ``held out``: corrected by the *other* captured expressions, this one reproduced (how the
  correction carries to an expression it was not given).

Also the time to make the rig and to solve one expression's weights.

Run: ``.venv/bin/python benchmarks/accuracy_personal_rig.py [--project out/demo/subject1]``
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from facesynth.expression.io import load_subject
from facesynth.paths import data_root
from facesynth.project import BuildSettings, add_photos, build_project, init_project
from facesynth.rig import PersonalRig, build_rig, correct_rig, solve_weights
from facesynth.rig.correct import fitted_weights
from facesynth.template import load_template
from facesynth.template.shape_model import mode_fields

EXPRESSIONS = ("neutral", "smile", "tongue-out", "tongue-side", "lips-pressed")


def _error_mm(rig: PersonalRig, target: np.ndarray, face: np.ndarray) -> tuple[float, dict[str, float]]:
    """The mean error (mm) of the rig's best blend of ``target`` over ``face``, and its weights."""
    errors, W = fitted_weights(rig, {"target": target}, face)
    return errors["target"], dict(zip(rig.names, (float(x) for x in W[0]), strict=True))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument(
        "--project", help="a built project (default: build UTwente subject1 in a temporary folder)"
    )
    args = parser.parse_args()
    template = load_template()
    face = template.region("narrow_face")
    with tempfile.TemporaryDirectory() as tmp:
        if args.project:
            root = Path(args.project)
        else:
            root = Path(tmp) / "subject1"
            ut = data_root() / "data" / "utwente-3cam" / "subject1"
            init_project(root, subject="subject1", settings=BuildSettings(camera_model="fixed-rig"))
            for e in EXPRESSIONS:
                add_photos(root, e, [ut / e / f"{v}.jpg" for v in ("left", "middle", "right")])
            t0 = time.perf_counter()
            build_project(root)
            print(f"built {root.name} ({len(EXPRESSIONS)} expressions) in {time.perf_counter() - t0:.1f} s")
        subject = load_subject(root / "subject")
    examples = {k: e.vertices for k, e in subject.expressions.items() if k != subject.neutral}
    t0 = time.perf_counter()
    transferred = build_rig(template, subject, correct=False).rig
    t_transfer = time.perf_counter() - t0
    names, fields = mode_fields("expression")
    neutral = subject.expressions[subject.neutral].vertices
    naive = PersonalRig(tuple(names), neutral, np.array(fields), transferred.eyes)
    t0 = time.perf_counter()
    corrected = correct_rig(transferred, examples, face).rig
    t_correct = time.perf_counter() - t0
    t0 = time.perf_counter()
    repeats = 20
    for _ in range(repeats):
        solve_weights(transferred, next(iter(examples.values())), face)
    t_solve = (time.perf_counter() - t0) / repeats
    print(f"\nmean vertex error over the narrow face (mm), {len(face)} vertices:")
    head = f"{'expression':>14} {'naive':>8} {'transferred':>12} {'corrected':>10} {'held out':>9}"
    print(f"{head}   weights (transferred rig)")
    rows = []
    for name, target in examples.items():
        e_naive, _ = _error_mm(naive, target, face)
        e_tr, w = _error_mm(transferred, target, face)
        e_co, _ = _error_mm(corrected, target, face)
        others = {k: v for k, v in examples.items() if k != name}
        held = correct_rig(transferred, others, face).rig if others else transferred
        e_ho, _ = _error_mm(held, target, face)
        rows.append((e_naive, e_tr, e_co, e_ho))
        top = ", ".join(f"{n} {v:.2f}" for n, v in sorted(w.items(), key=lambda x: -x[1])[:4])
        print(f"{name:>14} {e_naive:8.2f} {e_tr:12.2f} {e_co:10.2f} {e_ho:9.2f}   {top}")
    m = np.mean(rows, axis=0)
    print(f"{'mean':>14} {m[0]:8.2f} {m[1]:12.2f} {m[2]:10.2f} {m[3]:9.2f}")
    print(
        f"\ntimes: transfer of {len(names)} shapes {t_transfer:.2f} s, correction {t_correct:.2f} s, "
        f"one expression's weights {1000 * t_solve:.1f} ms (over {len(face)} vertices)"
    )


if __name__ == "__main__":
    main()
