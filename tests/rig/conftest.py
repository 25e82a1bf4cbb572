"""Shared fixtures of the rig tests: a synthetic person and the rig transferred onto them."""

from __future__ import annotations

import numpy as np
import pytest

from facesynth.expression import Subject, synthetic_subject
from facesynth.rig import PersonalRig, build_rig
from facesynth.template import Template


@pytest.fixture(scope="package")
def person(template: Template) -> Subject:
    """A random person (identity modes) in the paper's eight expressions, composed from ICT's
    shapes with known weights (:data:`facesynth.expression.EXPRESSION_RECIPES`)."""
    return synthetic_subject(3, template=template)


@pytest.fixture(scope="package")
def transferred(template: Template, person: Subject) -> PersonalRig:
    return build_rig(template, person, correct=False).rig


@pytest.fixture(scope="package")
def face(template: Template) -> np.ndarray:
    return template.region("narrow_face")
