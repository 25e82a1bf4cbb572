"""Named regions of the template: the parts and the narrow face, from the template data."""

from __future__ import annotations

import numpy as np
import pytest

from facesynth.errors import InputError
from facesynth.fit import face_error_mm
from facesynth.template import Template, template_regions
from facesynth.template.derive import ICT_PARTS, NARROW_FACE


def test_regions_are_the_parts_and_the_narrow_face(template: Template) -> None:
    assert dict(template.regions) == {**ICT_PARTS, "narrow_face": NARROW_FACE}
    assert template.regions is template_regions()  # read once, without the mesh files
    for name in template.parts:
        np.testing.assert_array_equal(template.region(name), template.part_vertices(name))
    narrow = template.region("narrow_face")
    assert narrow.dtype == np.int64
    np.testing.assert_array_equal(narrow, np.arange(*NARROW_FACE))
    assert narrow[-1] < template.regions["face"][1]  # the narrow face lies on the face part
    with pytest.raises(InputError, match=r"region 'nose' is unknown; the template has \["):
        template.region("nose")


def test_the_shape_error_is_measured_on_the_narrow_face_by_default(template: Template) -> None:
    rng = np.random.default_rng(0)
    fitted = template.vertices + rng.normal(0.0, 0.1, template.vertices.shape)
    narrow = np.arange(*NARROW_FACE)
    assert face_error_mm(fitted, template.vertices) == face_error_mm(fitted, template.vertices, region=narrow)
    assert face_error_mm(fitted, template.vertices) != face_error_mm(
        fitted, template.vertices, region=template.region("face")
    )


def test_the_face_centre_is_the_face_parts_bounding_box_centre(template: Template) -> None:
    from facesynth.template.regions import face_centre

    rng = np.random.default_rng(0)
    vertices = template.vertices + rng.normal(0.0, 0.5, template.vertices.shape)
    face = vertices[: template.regions["face"][1]]
    expect = 0.5 * (face.min(axis=0) + face.max(axis=0))
    centre = face_centre(vertices, template.regions)
    assert centre.shape == (3,)
    assert centre.dtype == np.float64
    np.testing.assert_array_equal(centre, expect)
    np.testing.assert_array_equal(face_centre(vertices), expect)  # the regions without the mesh
    # Far-off vertices beyond the face (the back of the head, the eyes) do not move it.
    vertices[template.regions["face"][1] :] += 100.0
    np.testing.assert_array_equal(face_centre(vertices), expect)
    with pytest.raises(InputError, match=r"vertices: expected shape \(V, 3\)"):
        face_centre(vertices[:, :2])
