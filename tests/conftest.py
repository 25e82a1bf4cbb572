"""Shared fixtures. The data root is ``$FACESYNTH_SHARED`` or ``../shared`` (see facesynth.paths)."""

from __future__ import annotations

import os

import pytest
from hypothesis import settings

from facesynth.template import Template, load_template

# Compiled kernels and the template cache make first calls slow; property tests must not time out.
settings.register_profile("facesynth", deadline=None, max_examples=60)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "facesynth"))


@pytest.fixture(scope="session")
def template() -> Template:
    return load_template()
