"""The operating system's refusals (disk full, read-only disk, a file where a folder should be)
come out as one line naming the file and what to do, with nothing half-written left behind
(issue 14's sixth finding: they escaped as tracebacks, and ``add`` left a partial ``.tmp``)."""

from __future__ import annotations

import errno
import os
import shutil
from pathlib import Path

import pytest

from facesynth.cli.app import main
from facesynth.oserrors import describe_os_error
from facesynth.paths import data_root
from facesynth.project import add_photos, init_project

SUBJECT = data_root() / "data" / "utwente-3cam" / "subject1"


def _full_disk(path: str | os.PathLike[str]) -> OSError:
    return OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))


def _leftovers(root: Path) -> list[Path]:
    return [p for p in root.rglob("*") if p.name.endswith(".tmp") or ".tmp" in p.name]


def test_the_message_names_the_file_and_what_to_do() -> None:
    line = describe_os_error(_full_disk("/data/p/photos/neutral/left.jpg"))
    assert line.startswith("/data/p/photos/neutral/left.jpg: No space left on device")
    assert "free some space" in line
    assert "\n" not in line
    assert "a file is where a folder is needed" in describe_os_error(
        NotADirectoryError(errno.ENOTDIR, "Not a directory", "out.txt/neutral")
    )


def test_a_full_disk_during_add_is_one_line_and_leaves_no_partial_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    root = tmp_path / "p"
    init_project(root, subject="s")
    add_photos(root, "neutral", [SUBJECT / "neutral" / "left.jpg"])
    before = (root / "project.json").read_bytes()

    def copy_half(src: str | os.PathLike[str], dst: str | os.PathLike[str]) -> None:
        Path(dst).write_bytes(Path(src).read_bytes()[:1000])  # the disk fills up part way
        raise _full_disk(dst)

    monkeypatch.setattr(shutil, "copyfile", copy_half)
    code = main(["add", str(root), "--expression", "neutral", str(SUBJECT / "neutral" / "middle.jpg")])
    err = capsys.readouterr().err
    assert code == 1
    assert err.count("\n") == 1
    assert "No space left on device" in err
    assert "free some space" in err
    assert "Traceback" not in err
    assert _leftovers(root) == []
    assert (root / "project.json").read_bytes() == before


def test_a_full_disk_during_a_build_is_one_line_and_keeps_what_was_saved(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    root = tmp_path / "p"
    init_project(root, subject="s")
    add_photos(root, "neutral", [SUBJECT / "neutral" / "left.jpg", SUBJECT / "neutral" / "middle.jpg"])
    before = (root / "project.json").read_bytes()
    real = os.fsync

    def fsync_full(fd: int) -> None:
        if os.fstat(fd).st_size > 5000:  # the first sizeable file the build saves
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real(fd)

    monkeypatch.setattr(os, "fsync", fsync_full)
    code = main(["build", str(root), "--until", "landmarks"])
    err = capsys.readouterr().err
    assert code == 1
    assert "No space left on device" in err
    assert "Traceback" not in err
    assert err.strip().count("\n") == 0
    assert _leftovers(root) == []
    assert (root / "project.json").read_bytes() == before


def test_a_file_where_a_folder_should_be(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    taken = tmp_path / "taken"
    taken.write_text("a file")
    code = main(["init", str(taken / "p")])
    err = capsys.readouterr().err
    assert code == 1
    assert "Traceback" not in err
    assert err.strip().count("\n") == 0
    assert "taken" in err


def test_export_into_a_file_named_as_the_obj_folder(
    tmp_path: Path, template, capsys: pytest.CaptureFixture[str]
) -> None:
    from facesynth.expression import synthetic_subject
    from facesynth.expression.io import save_subject

    root = tmp_path / "p"
    init_project(root, subject="syn")
    save_subject(
        root / "subject", synthetic_subject(1, template=template, textures=True, texture_size=32), template
    )
    taken = tmp_path / "me-obj"
    taken.write_text("a file, not a folder")
    code = main(["export", str(root), "-o", str(tmp_path / "me.glb"), "--obj-dir", str(taken)])
    err = capsys.readouterr().err
    assert code == 1
    assert "Traceback" not in err
    assert err.strip().count("\n") == 0
    assert "me-obj" in err
    assert "a file is where a folder is needed" in err or "a file is already there" in err
