from pathlib import Path

import numpy as np
import pytest

from facesynth.errors import TemplateError
from facesynth.template.obj import read_obj, read_obj_vertices, triangulate

OBJ = """# a quad and a triangle, with materials and a relative index
mtllib x.mtl
v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0
v 2 0 0
vt 0 0
vt 1 0
vt 1 1
vt 0 1
usemtl A
f 1/1 2/2 3/3 4/4
usemtl B
f 2/2 5/1 -3/3
"""


def test_reads_polygons_uvs_and_materials(tmp_path: Path) -> None:
    path = tmp_path / "m.obj"
    path.write_text(OBJ)
    mesh = read_obj(path)
    assert mesh.vertices.shape == (5, 3)
    assert mesh.uvs.shape == (4, 2)
    np.testing.assert_array_equal(mesh.faces, [[0, 1, 2, 3], [1, 4, 2, -1]])
    np.testing.assert_array_equal(mesh.face_uvs, [[0, 1, 2, 3], [1, 0, 2, -1]])
    assert mesh.materials == ("A", "B")
    np.testing.assert_array_equal(mesh.face_material, [0, 1])
    np.testing.assert_array_equal(read_obj_vertices(path), mesh.vertices)


def test_fan_triangulation_keeps_polygon_order_and_corners(tmp_path: Path) -> None:
    path = tmp_path / "m.obj"
    path.write_text(OBJ)
    mesh = read_obj(path)
    tris, src, corners = triangulate(mesh.faces)
    np.testing.assert_array_equal(tris, [[0, 1, 2], [0, 2, 3], [1, 4, 2]])
    np.testing.assert_array_equal(src, [0, 0, 1])
    np.testing.assert_array_equal(np.take_along_axis(mesh.faces[src], corners, axis=1), tris)


def test_malformed_files_raise(tmp_path: Path) -> None:
    path = tmp_path / "bad.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nf 1 2\n")
    with pytest.raises(TemplateError, match="fewer than 3"):
        read_obj(path)
    path.write_text("v 0 0 0\nf 1 2 9\n")
    with pytest.raises(TemplateError, match="does not exist"):
        read_obj(path)
    with pytest.raises(TemplateError, match="cannot read"):
        read_obj(tmp_path / "missing.obj")
