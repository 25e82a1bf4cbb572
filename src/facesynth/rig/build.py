"""A person's rig from their captured expressions: every ICT shape transferred onto the
neutral (:mod:`facesynth.rig.transfer`), then corrected by the captured expressions
(:mod:`facesynth.rig.correct`)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace

import numpy as np

from facesynth.errors import InputError
from facesynth.expression.model import Subject
from facesynth.geometry import cubic_ramp
from facesynth.rig.arkit import ARKIT_ONLY
from facesynth.rig.correct import Correction, captured_weights, correct_rig, fitted_weights
from facesynth.rig.model import PersonalRig
from facesynth.rig.solve import solve_weights
from facesynth.rig.transfer import DeformationTransfer
from facesynth.template import Template
from facesynth.template.shape_model import mode_fields

__all__ = ["RigBuild", "build_rig"]

# Where weights are fitted and errors measured: the face the landmarks and stereo points fix.
MEASURE_REGION = "narrow_face"


@dataclass(frozen=True)
class RigBuild:
    """A built rig.

    Attributes:
        rig: the person's rig (corrected when asked and there were examples).
        transferred: the rig before the correction.
        correction: the correction's report (None when not corrected).
        assigned: ARKit-only shape -> the captured expression it was made from.
    """

    rig: PersonalRig
    transferred: PersonalRig
    correction: Correction | None
    assigned: dict[str, str]


def build_rig(
    template: Template,
    subject: Subject,
    *,
    correct: bool = True,
    assign: Mapping[str, str] | None = None,
) -> RigBuild:
    """The rig of ``subject`` (its expressions aligned to its neutral, as a project's subject
    folder holds them).

    Args:
        correct: correct the transferred shapes by the captured expressions (needs one besides
            the neutral; without, the transferred rig is returned).
        assign: ARKit-only shape (``tongueOut``) -> captured expression to make it from: the
            part of that expression the transferred shapes do not explain.
    Raises:
        InputError: an unknown shape or expression in ``assign``.
    """
    assign = dict(assign or {})
    for shape, expr in assign.items():
        if shape not in ARKIT_ONLY:
            raise InputError(
                f"assign: {shape!r} is not an ARKit shape the template lacks ({', '.join(ARKIT_ONLY)})"
            )
        if expr not in subject.expressions or expr == subject.neutral:
            raise InputError(
                f"assign: {expr!r} is not a captured expression besides the neutral "
                f"(have {sorted(set(subject.expressions) - {subject.neutral})})"
            )
    neutral = subject.expressions[subject.neutral].vertices
    names, fields = mode_fields("expression")
    dt = DeformationTransfer(template, neutral)
    result = dt.transfer_all(names, np.asarray(template.vertices)[None] + fields)
    eyes = {k: np.asarray(template.rigid_groups[k], dtype=np.int64) for k in ("eye_left", "eye_right")}
    rig = PersonalRig(names=tuple(names), neutral=neutral, deltas=result.deltas(neutral), eyes=eyes)
    ids = template.region(MEASURE_REGION)
    examples = {k: e.vertices for k, e in subject.expressions.items() if k != subject.neutral}
    lower = _lower_face(template)
    for shape, expr in assign.items():
        fit = solve_weights(rig, examples[expr], ids)
        # What the generic shapes leave of that expression, below the nose: the rest of the
        # face's residual is the fit's error, not the shape.
        rest = lower[:, None] * (examples[expr] - rig.blend(fit.weights))
        rig = PersonalRig(
            names=(*rig.names, shape),
            neutral=neutral,
            deltas=np.concatenate([rig.deltas, rest[None]]),
            eyes=eyes,
        )
    only_for = dict(assign)  # an assigned shape explains its own expression only
    correction = None
    if correct and examples:
        correction = correct_rig(rig, examples, ids, only_for=only_for)
        transferred = replace(rig, captured=correction.captured_before)
        rig = correction.rig
    else:
        _, W = fitted_weights(rig, examples, ids, only_for)
        transferred = rig = replace(rig, captured=captured_weights(rig, examples, W))
    return RigBuild(rig=rig, transferred=transferred, correction=correction, assigned=assign)


def _lower_face(template: Template) -> np.ndarray:
    """(V,) 1 below the nose's tip, 0 from a centimetre above it (a smooth ramp between); 0 on
    the rigid parts."""
    y = np.asarray(template.vertices)[:, 1]
    nose = float(template.vertices[template.landmarks68[30], 1])
    out = cubic_ramp(nose + 1.0 - y)
    for ids in template.rigid_groups.values():
        out[ids] = 0.0
    return out
