import itertools
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from facesynth.paths import ict_facekit_dir
from facesynth.template import Template, load_ict_shape, load_template, template_data
from facesynth.template.derive import IBUG68_POSE13, build_template_data

N_VERTICES = 26719


def test_geometry_counts(template: Template) -> None:
    assert template.vertices.shape == (N_VERTICES, 3)
    assert template.faces.shape[1] == 4
    quads = np.sum(template.faces[:, 3] >= 0)
    tris = np.sum(template.faces[:, 3] < 0)
    assert len(template.triangles) == 2 * quads + tris
    assert template.uvs.shape[1] == 2
    assert np.all((template.triangle_uvs >= 0) & (template.triangle_uvs < len(template.uvs)))
    assert template.triangles.max() < N_VERTICES
    assert "M_Face" in template.materials


def test_parts_tile_the_vertex_range(template: Template) -> None:
    ranges = sorted(template.parts.values())
    assert ranges[0][0] == 0
    assert ranges[-1][1] == N_VERTICES
    for (_, stop), (start, _) in itertools.pairwise(ranges):
        assert stop == start
    assert len(template.part_vertices("eyeballs")) == 24591 - 21451


def test_landmark_sets(template: Template) -> None:
    assert template.landmarks68.shape == (68,)
    pose = template.landmark_set("pose13")
    assert len(pose) == 13
    for label, vertex in zip(pose.labels, pose.vertices, strict=True):
        assert vertex == template.landmarks68[IBUG68_POSE13[label]]
    dense = template.landmark_set("dense112")
    assert len(dense) == 112
    assert len(set(dense.vertices.tolist())) == 112
    v = template.vertices
    byname = dict(zip(pose.labels, pose.vertices, strict=True))
    # Subject's right is -x, the face looks toward +z, +y is up.
    assert v[byname["right_eye_outer"], 0] < 0 < v[byname["left_eye_outer"], 0]
    assert v[byname["nose_tip"], 2] == v[pose.vertices, 2].max()
    assert v[byname["chin"], 1] == v[pose.vertices, 1].min()
    with pytest.raises(ValueError, match="unknown"):
        template.landmark_set("pose14")


def test_stored_template_data_matches_its_derivation(template: Template) -> None:
    derived = build_template_data(template.vertices, template.landmarks68, template.triangles)
    assert derived == template_data()


def test_vertex_normals_face_outward_on_the_face(template: Template) -> None:
    n = template.normals
    nose = template.landmark_set("pose13").vertices[6]
    assert n[nose, 2] > 0.8
    np.testing.assert_allclose(np.linalg.norm(n[template.part_vertices("face")], axis=1), 1.0, atol=1e-9)


def test_shapes_load_with_template_topology(template: Template) -> None:
    jaw = load_ict_shape("jawOpen")
    assert jaw.shape == template.vertices.shape
    chin = template.landmark_set("pose13").vertices[12]
    assert jaw[chin, 1] < template.vertices[chin, 1] - 1.0  # the jaw drops
    with pytest.raises(ValueError, match="not found"):
        load_ict_shape("jawClosedTight")


def test_parsed_template_is_cached_and_invalidated(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    source = ict_facekit_dir()
    root = tmp_path / "root"
    folder = root / "assets" / "ict-facekit" / "FaceXModel"
    folder.mkdir(parents=True)
    for name in ("generic_neutral_mesh.obj", "vertex_indices.json"):
        shutil.copy(source / name, folder / name)
    cache = tmp_path / "cache"
    monkeypatch.setenv("FACESYNTH_CACHE", str(cache))
    first = load_template(root)
    entries = list(cache.glob("generic_neutral_mesh-template-*.npz"))
    assert len(entries) == 1
    np.testing.assert_array_equal(first.vertices, load_template().vertices)
    # Editing the source invalidates the entry: a new one is written for the new content.
    text = (
        (folder / "generic_neutral_mesh.obj").read_text().replace("v 0 -2.48251 11.8387", "v 0 -2.48251 11.9")
    )
    (folder / "generic_neutral_mesh.obj").write_text(text)
    from facesynth.template import ict

    ict._load.cache_clear()
    edited = load_template(root)
    assert edited.vertices[0, 2] == pytest.approx(11.9)
    assert len(list(cache.glob("generic_neutral_mesh-template-*.npz"))) == 2
    # A corrupt entry is rebuilt, not trusted.
    for entry in cache.glob("*.npz"):
        entry.write_bytes(b"garbage")
    ict._load.cache_clear()
    assert load_template(root).vertices[0, 2] == pytest.approx(11.9)
    ict._load.cache_clear()


def test_data_root_is_configurable(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from facesynth.errors import DataRootError
    from facesynth.paths import data_root

    monkeypatch.setenv("FACESYNTH_SHARED", str(tmp_path / "nowhere"))
    with pytest.raises(DataRootError, match="FACESYNTH_SHARED"):
        data_root()
    monkeypatch.setenv("FACESYNTH_SHARED", str(tmp_path))
    assert data_root() == tmp_path.resolve()
    with pytest.raises(DataRootError, match=r"generic_neutral_mesh\.obj"):
        ict_facekit_dir()


def test_vertex_indices_file_is_what_the_loader_reads() -> None:
    indices = json.loads((ict_facekit_dir() / "vertex_indices.json").read_text())
    np.testing.assert_array_equal(load_template().landmarks68, indices["idx_to_landmark_verts"])
