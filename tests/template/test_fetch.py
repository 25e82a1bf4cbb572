"""``facesynth template fetch``: the generic head from a local copy or archive of ICT-FaceKit,
found afterwards without a data root; the message when it is missing names the command."""

from __future__ import annotations

import shutil
import zipfile
from pathlib import Path

import pytest

from facesynth.cli.app import main
from facesynth.errors import DataRootError, InputError
from facesynth.paths import ict_facekit_dir, user_template_dir
from facesynth.template.fetch import fetch_template


def _fake_repo(root: Path) -> Path:
    """A tree shaped as the ICT-FaceKit repository (the files' contents do not matter here)."""
    model = root / "ICT-FaceKit-master" / "FaceXModel"
    model.mkdir(parents=True)
    (model / "generic_neutral_mesh.obj").write_text("v 0 0 0\n")
    (model / "vertex_indices.json").write_text("{}")
    (model / "jawOpen.obj").write_text("v 0 0 1\n")
    (root / "ICT-FaceKit-master" / "LICENSE").write_text("MIT License\n")
    return root / "ICT-FaceKit-master"


@pytest.fixture
def nowhere(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """No data root (an empty one) and an empty user data folder."""
    empty = tmp_path / "empty"
    empty.mkdir()
    monkeypatch.setenv("FACESYNTH_SHARED", str(empty))
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))
    return tmp_path


def test_a_missing_template_names_the_command(nowhere: Path) -> None:
    with pytest.raises(DataRootError, match="facesynth template fetch"):
        ict_facekit_dir()


@pytest.mark.parametrize("form", ["folder", "model folder", "zip", "tar.gz"])
def test_fetched_from_a_local_copy_it_is_found(nowhere: Path, form: str) -> None:
    repo = _fake_repo(nowhere / "download")
    if form == "folder":
        source: Path = repo
    elif form == "model folder":
        shutil.copyfile(repo / "LICENSE", repo / "FaceXModel" / "LICENSE")
        source = repo / "FaceXModel"
    else:
        source = Path(
            shutil.make_archive(str(nowhere / "ict"), "zip" if form == "zip" else "gztar", repo.parent)
        )
    done = fetch_template(source)
    assert done.folder == user_template_dir()
    assert (done.folder / "LICENSE").read_text().startswith("MIT")
    assert ict_facekit_dir() == user_template_dir() / "FaceXModel"
    assert (ict_facekit_dir() / "jawOpen.obj").is_file()


def test_a_second_fetch_replaces_the_first_whole(nowhere: Path) -> None:
    repo = _fake_repo(nowhere / "download")
    fetch_template(repo)
    (repo / "FaceXModel" / "jawOpen.obj").unlink()
    fetch_template(repo)
    assert not (user_template_dir() / "FaceXModel" / "jawOpen.obj").exists()


def test_bad_sources_are_refused_and_change_nothing(nowhere: Path) -> None:
    with pytest.raises(InputError, match="does not exist"):
        fetch_template(nowhere / "nope")
    (nowhere / "other").mkdir()
    with pytest.raises(InputError, match="no ICT-FaceKit FaceXModel"):
        fetch_template(nowhere / "other")
    bad = nowhere / "bad.zip"
    bad.write_bytes(b"not a zip")
    with pytest.raises(InputError, match="not a readable archive"):
        fetch_template(bad)
    assert not user_template_dir().exists()


def test_the_command(nowhere: Path, capsys: pytest.CaptureFixture[str]) -> None:
    repo = _fake_repo(nowhere / "download")
    archive = nowhere / "ict.zip"
    with zipfile.ZipFile(archive, "w") as z:
        for f in repo.rglob("*"):
            z.write(f, f.relative_to(repo.parent))
    assert main(["template", "fetch", "--from", str(archive)]) == 0
    assert "MIT licence" in capsys.readouterr().out
    assert main(["template", "fetch", "--from", str(nowhere / "nope")]) == 1


def test_a_folder_of_other_files_is_never_replaced(nowhere: Path) -> None:
    repo = _fake_repo(nowhere / "download")
    mine = nowhere / "mydocs"
    mine.mkdir()
    (mine / "thesis.txt").write_text("years of work")
    with pytest.raises(InputError, match="other files"):
        fetch_template(repo, to=mine)
    assert (mine / "thesis.txt").read_text() == "years of work"
    (mine / "thesis.txt").unlink()
    assert fetch_template(repo, to=mine).folder == mine  # an empty folder is fine
