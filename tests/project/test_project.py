"""Projects: init, add, validation, refusal of newer versions, bad photographs."""

from __future__ import annotations

import json
import struct
import zlib
from pathlib import Path

import pytest

from facesynth.errors import InputError, ProjectError
from facesynth.paths import data_root
from facesynth.project import add_photos, init_project, load_project

SUBJECT = data_root() / "data" / "utwente-3cam" / "subject1"


def _project(tmp_path: Path) -> Path:
    root = tmp_path / "proj"
    init_project(root, subject="s1")
    return root


def test_init_add_load(tmp_path: Path) -> None:
    root = _project(tmp_path)
    add_photos(
        root,
        "neutral",
        [SUBJECT / "neutral" / f"{v}.jpg" for v in ("left", "middle")],
        azimuth_deg={"left": -20},
    )
    p = load_project(root)
    assert p.subject == "s1"
    photos = p.expressions["neutral"].photos
    assert list(photos) == ["left", "middle"]
    assert photos["left"].azimuth_deg == -20
    assert photos["middle"].azimuth_deg is None
    assert (root / photos["left"].path).read_bytes() == (SUBJECT / "neutral" / "left.jpg").read_bytes()
    with pytest.raises(ProjectError, match="already a project"):
        init_project(root)


def test_newer_version_is_refused_and_left_alone(tmp_path: Path) -> None:
    root = _project(tmp_path)
    doc = json.loads((root / "project.json").read_text())
    doc["format"] = "facesynth/project@7"
    text = json.dumps(doc)
    (root / "project.json").write_text(text)
    with pytest.raises(ProjectError, match="newer facesynth"):
        load_project(root)
    with pytest.raises(ProjectError, match="newer facesynth"):
        add_photos(root, "neutral", [SUBJECT / "neutral" / "left.jpg"])
    assert (root / "project.json").read_text() == text


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"subject": ""}, "'subject' must be"),
        ({"settings": {"texture_size": 5}}, "settings.texture_size"),
        ({"settings": {"drop_occluders": "yes"}}, "settings.drop_occluders"),
        ({"settings": {"colour": 1}}, "unknown field"),
        (
            {"expressions": {"neutral": {"photos": {"left": {"azimuth_deg": 3}}}}},
            r"photos.left: expected an object with a 'path'",
        ),
        ({"expressions": {"bad name!": {"photos": {}}}}, "not a usable name"),
    ],
)
def test_malformed_documents_name_the_field(tmp_path: Path, change: dict, message: str) -> None:
    root = _project(tmp_path)
    doc = json.loads((root / "project.json").read_text())
    doc.update(change)
    (root / "project.json").write_text(json.dumps(doc))
    with pytest.raises(ProjectError, match=message):
        load_project(root)


def test_not_a_project(tmp_path: Path) -> None:
    with pytest.raises(ProjectError, match="not a facesynth project"):
        load_project(tmp_path)
    (tmp_path / "project.json").write_text("{ not json")
    with pytest.raises(ProjectError, match="not valid JSON"):
        load_project(tmp_path)


def _png_header_only(path: Path, width: int, height: int) -> None:
    """A PNG whose header claims ``width x height`` (its pixel data is a stub): reading the
    header is enough for the size check, so the test needs no gigabytes."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    path.write_bytes(
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", ihdr)
        + chunk(b"IDAT", zlib.compress(b"\0" * 16))
        + chunk(b"IEND", b"")
    )


def test_bad_photographs_change_nothing(tmp_path: Path) -> None:
    root = _project(tmp_path)
    add_photos(root, "neutral", [SUBJECT / "neutral" / "left.jpg", SUBJECT / "neutral" / "middle.jpg"])
    before = (root / "project.json").read_bytes()
    corrupt = tmp_path / "right.jpg"
    corrupt.write_bytes((SUBJECT / "neutral" / "right.jpg").read_bytes()[:2000])
    huge = tmp_path / "huge.png"
    _png_header_only(huge, 20000, 20000)
    garbage = tmp_path / "notes.jpg"
    garbage.write_bytes(b"these are not pixels")
    with pytest.raises(InputError, match="20000 x 20000"):
        add_photos(root, "neutral", [huge])
    with pytest.raises(InputError, match="not a readable image"):
        add_photos(root, "neutral", [garbage])
    # A truncated JPEG's header is fine: it is decoded whole when added, and refused then.
    with pytest.raises(InputError, match="truncated"):
        add_photos(root, "smile", [corrupt, SUBJECT / "smile" / "middle.jpg"])
    assert "smile" not in json.loads((root / "project.json").read_text())["expressions"]
    assert (
        json.loads((root / "project.json").read_text())["expressions"]["neutral"]
        == json.loads(before)["expressions"]["neutral"]
    )
    with pytest.raises(ProjectError, match="both give the view name"):
        add_photos(root, "neutral", [SUBJECT / "neutral" / "left.jpg", SUBJECT / "smile" / "left.jpg"])
