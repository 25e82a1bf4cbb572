import copy
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from facesynth.annotations import Annotations, load_annotations, save_annotations
from facesynth.errors import AnnotationError, FormatError

DOC: dict[str, Any] = {
    "format": "facesynth/annotations@1",
    "expression": "neutral",
    "images": {
        "middle": {"path": "middle.jpg", "width": 1024, "height": 1024, "azimuth_deg": 0},
        "left": {
            "path": "left.jpg",
            "width": 1024,
            "height": 768,
            "azimuth_deg": -20,
            "focal_px": 1550.0,
        },
    },
    "points": [
        {
            "vertex": 1225,
            "label": "jaw_0",
            "use": "pose",
            "at": {"middle": [412.5, 633.0], "left": [380.2, 640.1]},
        },
        {"vertex": 4857, "use": "refine", "at": {"middle": [512.0, 500.0]}},
    ],
    "curves": [{"polyline": "left_upper_eyelid", "at": {"middle": [[400, 400], [410, 395], [420, 398]]}}],
}


def write(tmp_path: Path, doc: dict[str, Any]) -> Path:
    path = tmp_path / "annotations.json"
    path.write_text(json.dumps(doc))
    return path


def test_load_and_round_trip(tmp_path: Path) -> None:
    ann = load_annotations(write(tmp_path, DOC))
    assert list(ann.images) == ["middle", "left"]
    assert ann.images["left"].focal_px == 1550.0
    assert ann.images["left"].height == 768
    assert ann.images["middle"].elevation_deg == 0.0
    assert [p.vertex for p in ann.points_for("pose")] == [1225]
    assert [p.vertex for p in ann.points_for("refine")] == [4857]
    np.testing.assert_allclose(ann.points[0].at["left"], [380.2, 640.1])
    assert ann.curves[0].at["middle"].shape == (3, 2)
    assert ann.image_path("middle") == tmp_path.resolve() / "middle.jpg"
    out = tmp_path / "again.json"
    save_annotations(out, ann)
    again = load_annotations(out)
    assert again.to_json() == ann.to_json()


def broken(path: str, value: Any) -> dict[str, Any]:
    doc = copy.deepcopy(DOC)
    target: Any = doc
    keys = path.split(".")
    for key in keys[:-1]:
        target = target[int(key)] if isinstance(target, list) else target[key]
    last = keys[-1]
    if value is KeyError:
        del target[last]
    elif isinstance(target, list):
        target[int(last)] = value
    else:
        target[last] = value
    return doc


@pytest.mark.parametrize(
    ("path", "value", "message"),
    [
        ("points.0.at.right", [1.0, 2.0], "unknown image 'right'"),
        ("points.1.vertex", 1225, "duplicate point: vertex 1225"),
        ("points.0.at.middle", [1100.0, 10.0], "outside image 'middle'"),
        ("points.0.at.left", [10.0, 800.0], r"outside image 'left' \(1024x768\)"),
        ("points.0.at.middle", [float("nan"), 10.0], "finite"),
        ("points.0.at.middle", [1.0], r"expected \[x, y\]"),
        ("points.0.use", "maybe", "expected 'pose' or 'refine'"),
        ("points.0.vertex", -3, "non-negative"),
        ("points.0.vertex", 1.5, "integer vertex id"),
        ("images.left.width", KeyError, "missing 'width'"),
        ("images.left.azimuth_deg", "north", "expected a number"),
        ("images.left.focal_px", -5.0, "focal_px"),
        ("curves.0.at.middle", [[1, 2]], "at least 2"),
        ("curves.0.at.nowhere", [[1, 2], [3, 4]], "unknown image 'nowhere'"),
        ("images", {}, "lists no images"),
    ],
)
def test_invalid_documents_name_the_problem(tmp_path: Path, path: str, value: Any, message: str) -> None:
    with pytest.raises(AnnotationError, match=message):
        load_annotations(write(tmp_path, broken(path, value)))


def test_nan_in_the_file_is_refused(tmp_path: Path) -> None:
    text = json.dumps(DOC).replace("412.5", "NaN")
    path = tmp_path / "a.json"
    path.write_text(text)
    with pytest.raises(AnnotationError, match="finite"):
        load_annotations(path)


def test_vertex_range_is_checked_against_the_template(tmp_path: Path) -> None:
    ann = load_annotations(write(tmp_path, DOC))
    ann.check_vertices(26719)
    with pytest.raises(AnnotationError, match="vertex 4857 out of range: the template has 4000"):
        ann.check_vertices(4000)


def test_unknown_format_versions_are_refused(tmp_path: Path) -> None:
    with pytest.raises(FormatError, match="unsupported version 'facesynth/annotations@9'"):
        load_annotations(write(tmp_path, broken("format", "facesynth/annotations@9")))
    with pytest.raises(FormatError, match="expected 'facesynth/annotations@1'"):
        load_annotations(write(tmp_path, broken("format", "facesynth/cameras@1")))


def test_programmatic_construction_is_validated() -> None:
    ann = Annotations.from_json(DOC)
    with pytest.raises(AnnotationError, match="duplicate"):
        Annotations(ann.expression, ann.images, (*ann.points, ann.points[0]))
