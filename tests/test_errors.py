"""Typed errors: what is missing from a project is a NotFoundError (the studio answers 404)."""

from __future__ import annotations

from pathlib import Path

import pytest

from facesynth.errors import NotFoundError, ProjectError
from facesynth.project import init_project, load_project


def test_an_expression_not_in_the_project_is_not_found(tmp_path: Path) -> None:
    init_project(tmp_path / "proj")
    project = load_project(tmp_path / "proj")
    with pytest.raises(NotFoundError, match=r"^expression 'smile': not in the project") as info:
        project.require("smile")
    assert isinstance(info.value, ProjectError)  # callers catching ProjectError still do
