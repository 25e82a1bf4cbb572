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


@pytest.mark.parametrize(("umask", "mode"), [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_new_files_get_the_users_umask(tmp_path, umask: int, mode: int) -> None:
    old = os.umask(umask)
    try:
        atomic_write_bytes(tmp_path / "a.json", b"{}")
    finally:
        os.umask(old)
    assert (tmp_path / "a.json").stat().st_mode & 0o777 == mode


def test_an_existing_files_permissions_are_kept(tmp_path) -> None:
    path = tmp_path / "a.json"
    path.write_bytes(b"{}")
    path.chmod(0o640)
    atomic_write_bytes(path, b'{"b": 1}')
    assert path.stat().st_mode & 0o777 == 0o640
    assert path.read_bytes() == b'{"b": 1}'
