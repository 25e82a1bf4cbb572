import json
import os

import pytest

from facesynth.errors import FormatError
from facesynth.fileio import atomic_write_bytes, atomic_write_json, read_versioned_json


def test_atomic_write_replaces_and_leaves_no_temporary_files(tmp_path) -> None:
    path = tmp_path / "doc.json"
    atomic_write_json(path, {"format": "x@1", "a": 1})
    atomic_write_json(path, {"format": "x@1", "a": 2})
    assert json.loads(path.read_text())["a"] == 2
    assert sorted(os.listdir(tmp_path)) == ["doc.json"]


def test_a_failed_write_keeps_the_old_file(tmp_path) -> None:
    path = tmp_path / "doc.json"
    atomic_write_json(path, {"format": "x@1", "a": 1})
    with pytest.raises(ValueError, match="Out of range float"):
        atomic_write_json(path, {"format": "x@1", "a": float("nan")})
    assert json.loads(path.read_text())["a"] == 1

    with pytest.raises(TypeError):
        atomic_write_bytes(path, 12)  # type: ignore[arg-type]
    assert json.loads(path.read_text())["a"] == 1
    assert sorted(os.listdir(tmp_path)) == ["doc.json"]


def test_versioned_reader_names_the_problem(tmp_path) -> None:
    path = tmp_path / "doc.json"
    with pytest.raises(FormatError, match="no such file"):
        read_versioned_json(path, "facesynth/x@1")
    path.write_text(json.dumps([1, 2]))
    with pytest.raises(FormatError, match="expected a JSON object"):
        read_versioned_json(path, "facesynth/x@1")
    path.write_text(json.dumps({"format": "other@1"}))
    with pytest.raises(FormatError, match="expected 'facesynth/x@1'"):
        read_versioned_json(path, "facesynth/x@1")
