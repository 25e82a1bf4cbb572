from pathlib import Path

import numpy as np
import pytest

from facesynth.errors import InputError, TemplateError
from facesynth.meshio import (
    obj_unit_cm,
    read_mtl_textures,
    read_obj,
    read_obj_vertices,
    texture_file_names,
    triangulate,
    write_mtl,
    write_obj,
    write_triangle_obj,
)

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


def test_write_obj_keeps_polygons_uvs_and_materials(tmp_path: Path) -> None:
    path = tmp_path / "m.obj"
    path.write_text(OBJ)
    mesh = read_obj(path)
    moved = mesh.vertices + np.array([0.5, -1.25, 2.0])
    out = tmp_path / "out.obj"
    write_obj(out, mesh, moved, comment="two\nlines", mtllib="out.mtl")
    again = read_obj(out)
    np.testing.assert_allclose(again.vertices, moved, atol=1e-6)
    np.testing.assert_array_equal(again.faces, mesh.faces)  # the quad stays a quad
    np.testing.assert_array_equal(again.face_uvs, mesh.face_uvs)
    np.testing.assert_array_equal(again.face_material, mesh.face_material)
    assert again.materials == mesh.materials
    text = out.read_text()
    assert "# two\n# lines\nmtllib out.mtl\n" in text
    # The unit comment facesynth writes is read back; an OBJ that says none has no unit.
    assert obj_unit_cm(out) is None
    assert obj_unit_cm(path) is None
    for unit, cm in (("metres", 100.0), ("centimetres", 1.0)):
        write_obj(out, mesh, moved, comment=f"exported\nunits: {unit}", mtllib="out.mtl")
        assert obj_unit_cm(out) == cm


def test_meshes_written_one_after_another_keep_their_own_vertices(template, tmp_path: Path) -> None:
    # The template's polygon lines are formatted once and kept (it hashes by identity); each
    # file still has its own vertices, and a topology written in between its own polygons.
    path = tmp_path / "m.obj"
    path.write_text(OBJ)
    small = read_obj(path)
    for k in range(2):
        moved = template.vertices * (1.0 + 0.1 * k)
        write_obj(tmp_path / f"{k}.obj", template, moved)
        write_obj(tmp_path / f"small{k}.obj", small, small.vertices + k)
    from facesynth.meshio import _POLYGON_BLOCKS

    assert template in _POLYGON_BLOCKS
    for k in range(2):
        np.testing.assert_allclose(
            read_obj_vertices(tmp_path / f"{k}.obj"), template.vertices * (1.0 + 0.1 * k), atol=1e-5
        )
        again = read_obj(tmp_path / f"small{k}.obj")
        np.testing.assert_allclose(again.vertices, small.vertices + k, atol=1e-6)
        np.testing.assert_array_equal(again.faces, small.faces)
    texts = [(tmp_path / f"{k}.obj").read_text() for k in range(2)]
    assert texts[0].split("\nvt ", 1)[1] == texts[1].split("\nvt ", 1)[1]
    assert texts[0].count("\nf ") == len(template.faces)


def test_write_obj_refuses_another_vertex_count_or_nan(tmp_path: Path) -> None:
    path = tmp_path / "m.obj"
    path.write_text(OBJ)
    mesh = read_obj(path)
    with pytest.raises(InputError, match=r"vertices: expected shape \(5, 3\)"):
        write_obj(tmp_path / "x.obj", mesh, mesh.vertices[:4])
    bad = mesh.vertices.copy()
    bad[0, 0] = np.nan
    with pytest.raises(InputError, match="finite"):
        write_obj(tmp_path / "x.obj", mesh, bad)
    assert not (tmp_path / "x.obj").exists()


def test_one_naming_scheme_for_material_textures(tmp_path: Path) -> None:
    names = texture_file_names("texture", ["M_Face", "M_Teeth", "M_EyeLeft"])
    assert names == {
        "M_Face": "texture.png",
        "M_Teeth": "texture_M_Teeth.png",
        "M_EyeLeft": "texture_M_EyeLeft.png",
    }
    assert texture_file_names("skin", [""]) == {"": "skin.png"}
    write_mtl(tmp_path / "m.mtl", {**names, "M_Overlay": None})
    assert read_mtl_textures(tmp_path / "m.mtl") == names  # in order; the overlay has no map
    assert "newmtl M_Overlay\nKd 1 1 1\nd 0\n" in (tmp_path / "m.mtl").read_text()


def test_triangle_obj_with_its_texture(tmp_path: Path) -> None:
    v = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0]])
    uv = np.array([[0.0, 0], [1, 0], [0, 1]])
    tri = np.array([[0, 1, 2]])
    write_triangle_obj(tmp_path / "c.obj", v, uv, tri, tri, texture_file="c.png")
    mesh = read_obj(tmp_path / "c.obj")
    np.testing.assert_allclose(mesh.vertices, v)
    np.testing.assert_array_equal(mesh.faces, tri)
    assert mesh.materials == ("skin",)
    assert read_mtl_textures(tmp_path / "c.mtl") == {"skin": "c.png"}
