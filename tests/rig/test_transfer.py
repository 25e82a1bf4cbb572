"""Deformation transfer of the generic shapes onto a person (Sumner and Popović 2004)."""

from __future__ import annotations

import numpy as np
import pytest

from facesynth.errors import InputError
from facesynth.rig import DeformationTransfer
from facesynth.template import Template
from facesynth.template.shape_model import compose_shape, mode_fields, random_identity

# Onto the generic neutral the generic shapes come back exactly off the rigid parts (cm) ...
SELF_TOL_CM = 1e-8
# ... and within this on the rigid parts, whose generic motion is not quite rigid (jawOpen's
# lower teeth bend by 0.23 mm).
SELF_RIGID_TOL_CM = 0.03
# On a different person, the transferred motion stays within this fraction of the generic
# motion from the ICT model's own linear composition (its truth for that person).
LINEAR_SHARE = 0.12


@pytest.fixture(scope="module")
def shapes(template: Template) -> tuple[tuple[str, ...], np.ndarray]:
    names, fields = mode_fields("expression")
    return names, np.asarray(template.vertices)[None] + fields


def test_generic_shapes_onto_the_generic_neutral_come_back(template: Template, shapes) -> None:
    names, targets = shapes
    dt = DeformationTransfer(template, template.vertices)
    rigid = np.zeros(template.n_vertices, bool)
    for ids in template.rigid_groups.values():
        rigid[ids] = True
    for name, target in zip(names, targets, strict=True):
        err = np.linalg.norm(dt.transfer(target) - target, axis=1)
        assert err[~rigid].max() < SELF_TOL_CM, name
        assert err[rigid].max() < SELF_RIGID_TOL_CM, name


def test_on_another_person_the_motion_follows_the_model(template: Template, shapes) -> None:
    """The ICT model composes a person's expression as their neutral plus the generic motion;
    the transfer moves each triangle as the generic one deforms, so it agrees with that up to
    the person's proportions, never moving what the shape does not move."""
    names, targets = shapes
    person = compose_shape(template, random_identity(np.random.default_rng(7), sigma=1.5))
    dt = DeformationTransfer(template, person)
    face = template.region("narrow_face")
    for name in ("jawOpen", "mouthSmile_L", "eyeBlink_R", "browInnerUp_L", "mouthPucker"):
        generic = targets[names.index(name)] - template.vertices
        moved = dt.transfer(targets[names.index(name)]) - person
        motion = np.linalg.norm(generic[face], axis=1)
        active = motion > 0.05
        off = np.linalg.norm((moved - generic)[face], axis=1)
        assert off[active].mean() < LINEAR_SHARE * motion[active].mean(), name
        still = np.linalg.norm(generic, axis=1) < 1e-9
        for ids in template.rigid_groups.values():
            still[ids] = False  # a rigid part turning about a point moves all of it
        assert np.abs(moved[still]).max() < 1e-9, name  # nothing moves where the shape does not


def test_rigid_parts_stay_rigid(template: Template, shapes) -> None:
    names, targets = shapes
    person = compose_shape(template, random_identity(np.random.default_rng(8), sigma=1.5))
    dt = DeformationTransfer(template, person)
    opened = dt.transfer(targets[names.index("jawOpen")])
    lower = template.rigid_groups["teeth_lower"]
    sample = lower[:: max(1, len(lower) // 200)]
    before = np.linalg.norm(person[sample, None] - person[None, sample], axis=2)
    after = np.linalg.norm(opened[sample, None] - opened[None, sample], axis=2)
    np.testing.assert_allclose(after, before, atol=1e-9)
    assert np.linalg.norm(opened[lower] - person[lower], axis=1).mean() > 0.3  # the jaw took them
    for eye in ("eye_left", "eye_right"):
        ids = template.rigid_groups[eye]
        np.testing.assert_array_equal(opened[ids], person[ids])


def test_bad_input_is_named(template: Template) -> None:
    with pytest.raises(InputError, match="neutral"):
        DeformationTransfer(template, np.zeros((10, 3)))
    dt = DeformationTransfer(template, template.vertices)
    with pytest.raises(InputError, match="shape"):
        dt.transfer(np.zeros((5, 3)))
    with pytest.raises(InputError, match="shapes"):
        dt.transfer_all(["a", "b"], np.zeros((1, template.n_vertices, 3)))
