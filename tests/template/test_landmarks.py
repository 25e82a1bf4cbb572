"""The roles of the iBUG-68 landmarks (facesynth.template.landmarks)."""

from __future__ import annotations

import numpy as np

from facesynth.landmarks import annotate
from facesynth.synth import make_scene
from facesynth.template import IBUG_POSE, IBUG_REFINE, Template
from facesynth.template.landmarks import IBUG_EYELIDS, IBUG_INNER_LIPS, IBUG_JAW


def test_the_68_points_are_refine_or_pose_points() -> None:
    assert IBUG_REFINE == IBUG_JAW + IBUG_EYELIDS + IBUG_INNER_LIPS
    assert len(IBUG_REFINE) == 33
    assert len(IBUG_POSE) == 35
    assert sorted(IBUG_REFINE + IBUG_POSE) == list(range(68))
    # In iBUG order, as the index arrays into (68, 2) landmarks were built before.
    assert tuple(i for i in range(68) if i not in IBUG_REFINE) == IBUG_POSE
    assert list(IBUG_POSE) == sorted(IBUG_POSE)
    # The landmark stage's names are the same objects.
    assert annotate.IBUG_REFINE is IBUG_REFINE
    assert annotate.IBUG_JAW is IBUG_JAW


def test_automatic_annotations_mark_the_pose_points_for_pose(template: Template) -> None:
    scene = make_scene(0, n_cameras=3, landmarks="ibug68")
    truth = scene.truth
    pixels = {
        v: np.array([c.project(truth.points[int(i)][None])[0] for i in template.landmarks68])
        for v, c in truth.cameras.items()
    }
    ann = annotate.landmark_annotations("neutral", scene.annotations.images, pixels, template)
    pose = [p.vertex for p in ann.points_for("pose")]
    assert pose == [int(template.landmarks68[i]) for i in IBUG_POSE]
