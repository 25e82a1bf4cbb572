"""USD export, read back with OpenUSD's own ``pxr``: the mesh, its blend shapes, the expression
variants' textures, and the skeleton's animation baked by UsdSkel against facesynth's pose."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from pxr import Sdf, Usd, UsdGeom, UsdSkel  # usd-core: the test set-up installs facesynth[usd]

from facesynth.animation import Keyframe, Timeline
from facesynth.errors import InputError
from facesynth.export import timeline_motion, timeline_weights
from facesynth.export.gltf import CM_TO_M
from facesynth.export.usd import write_usd
from facesynth.expression import Subject, synthetic_subject
from facesynth.template import Template
from tests.export.test_gltf import posed_at

POSITION_TOL_M = 2e-6  # float32 of positions of tens of centimetres, through the skinning


@pytest.fixture(scope="module")
def subject(template: Template) -> Subject:
    s = synthetic_subject(3, template=template, textures=True, texture_size=64)
    # The smile wears its own (tinted) pictures, as a built expression does.
    happy = s.expressions["happy"]
    tinted = {m: np.clip(t * np.float32(0.8) + np.float32(0.1), 0, 1) for m, t in happy.textures.items()}
    exprs = dict(s.expressions)
    exprs["happy"] = replace(happy, textures=tinted)
    return Subject(s.name, exprs, s.neutral)


def _timeline(names: list[str]) -> Timeline:
    return Timeline(
        duration=2.0,
        tracks={
            "blend": [Keyframe(0.0, {"neutral": 1.0}), Keyframe(2.0, {names[0]: 0.7, names[1]: 0.3})],
            "pose": [
                Keyframe(0.0, {"rotation_deg": [0, 0, 0], "translation": [0, 0, 0]}),
                Keyframe(2.0, {"rotation_deg": [-25, 10, 4], "translation": [1, -0.5, 2]}),
            ],
            "gaze": [Keyframe(0.0, [0, 0]), Keyframe(2.0, [-15, 10])],
        },
        fps=5.0,
    )


def test_usd_reads_back_as_the_subject(tmp_path: Path, subject: Subject, template: Template) -> None:
    path = tmp_path / "head.usda"
    summary = write_usd(path, subject, template)
    assert summary.blend_shapes == tuple(n for n in subject.names if n != subject.neutral)
    assert all(Path(f).is_file() for f in summary.texture_files)
    stage = Usd.Stage.Open(str(path))
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert stage.GetDefaultPrim().GetPath() == Sdf.Path("/Head")
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/Head/Mesh"))
    points = np.asarray(mesh.GetPointsAttr().Get(), dtype=np.float64)
    ids = np.asarray(UsdGeom.PrimvarsAPI(mesh.GetPrim()).GetPrimvar("facesynth:templateVertex").Get())
    neutral = subject.expressions[subject.neutral].vertices
    np.testing.assert_allclose(points, neutral[ids] * CM_TO_M, atol=POSITION_TOL_M)
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get())
    assert set(counts.tolist()) <= {3, 4}
    assert np.count_nonzero(counts == 4) > 0.9 * len(counts)
    # Each blend shape, at weight 1, is its expression.
    binding = UsdSkel.BindingAPI(mesh.GetPrim())
    names = list(binding.GetBlendShapesAttr().Get())
    assert names == list(summary.blend_shapes)
    for name, target in zip(names, binding.GetBlendShapeTargetsRel().GetTargets(), strict=True):
        shape = UsdSkel.BlendShape(stage.GetPrimAtPath(target))
        moved = points.copy()
        sparse = np.asarray(shape.GetPointIndicesAttr().Get())
        moved[sparse] += np.asarray(shape.GetOffsetsAttr().Get(), dtype=np.float64)
        np.testing.assert_allclose(
            moved, subject.expressions[name].vertices[ids] * CM_TO_M, atol=POSITION_TOL_M
        )
    # Without a timeline the skeleton's animation holds weights 0 and the rest pose, so that a
    # tool can set a weight: at weight 1, UsdSkel's skinning gives the expression.
    anim = UsdSkel.Animation(stage.GetPrimAtPath("/Head/Skeleton/Animation"))
    assert list(anim.GetBlendShapeWeightsAttr().Get()) == [0.0] * len(names)
    anim.GetBlendShapeWeightsAttr().Set([1.0 if n == "happy" else 0.0 for n in names])
    assert UsdSkel.BakeSkinning(stage.Traverse())
    baked = np.asarray(mesh.GetPointsAttr().Get(Usd.TimeCode.Default()), dtype=np.float64)
    np.testing.assert_allclose(
        baked, subject.expressions["happy"].vertices[ids] * CM_TO_M, atol=5 * POSITION_TOL_M
    )
    # The expression variant chooses each expression's pictures; the neutral's are selected.
    vset = stage.GetPrimAtPath("/Head").GetVariantSets().GetVariantSet("expression")
    assert sorted(vset.GetVariantNames()) == sorted(subject.names)
    assert vset.GetVariantSelection() == subject.neutral
    file_input = stage.GetPrimAtPath("/Head/Materials/M_Face/Texture").GetAttribute("inputs:file")
    from facesynth.images import load_image

    def face_picture() -> np.ndarray:
        asset = file_input.Get()
        return np.asarray(load_image(asset.resolvedPath), dtype=np.float64)

    np.testing.assert_allclose(
        face_picture(), subject.expressions["neutral"].textures["M_Face"], atol=0.6 / 255
    )
    vset.SetVariantSelection("happy")
    np.testing.assert_allclose(
        face_picture(), subject.expressions["happy"].textures["M_Face"], atol=0.6 / 255
    )


@pytest.mark.parametrize("suffix", [".usdz", ".usdc"])
def test_usd_animation_is_facesynths_pose_when_usdskel_bakes_it(
    tmp_path: Path, subject: Subject, template: Template, suffix: str
) -> None:
    """UsdSkel's own skinning (blend shapes, then the head and eye joints) of every frame puts
    every point where facesynth's renderer does for the timeline's blend, head pose and gaze."""
    names = [n for n in subject.names if n != subject.neutral]
    timeline = _timeline(names)
    path = tmp_path / f"head{suffix}"
    summary = write_usd(
        path,
        subject,
        template,
        weights_over_time=timeline_weights(timeline, subject),
        motion=timeline_motion(timeline),
        fps=5.0,
    )
    assert summary.animation_frames == 11
    stage = Usd.Stage.Open(str(path))
    assert stage.GetTimeCodesPerSecond() == 5.0
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/Head/Mesh"))
    ids = np.asarray(UsdGeom.PrimvarsAPI(mesh.GetPrim()).GetPrimvar("facesynth:templateVertex").Get())
    assert UsdSkel.BakeSkinning(stage.Traverse())
    groups = dict(template.rigid_groups)
    for frame in (0, 4, 7, 10):
        expected = posed_at(timeline, frame / 5.0, subject, groups)
        baked = np.asarray(mesh.GetPointsAttr().Get(float(frame)), dtype=np.float64)
        np.testing.assert_allclose(baked, expected[ids] * CM_TO_M, atol=5 * POSITION_TOL_M)


def test_bad_usd_requests(tmp_path: Path, subject: Subject, template: Template) -> None:
    with pytest.raises(InputError, match="usda"):
        write_usd(tmp_path / "head.fbx", subject, template)
    with pytest.raises(InputError, match="unknown expression"):
        write_usd(
            tmp_path / "head.usda",
            subject,
            template,
            weights_over_time=(np.array([0.0, 1.0]), {"nobody": np.zeros(2)}),
        )
    assert not (tmp_path / "head.usda").exists()
    assert list(tmp_path.iterdir()) == []  # nothing half-written


def test_usd_holds_what_the_glb_holds(tmp_path: Path, subject: Subject, template: Template) -> None:
    """The same model in both files: every (point, UV) pair, the triangles (USD's polygons
    fanned), and every blend shape's offsets equal to the morph target's."""
    import pygltflib

    from facesynth.export import write_glb
    from tests.export.test_gltf import _array

    write_glb(tmp_path / "head.glb", subject, template, variants=False)
    write_usd(tmp_path / "head.usdc", subject, template)
    gltf = pygltflib.GLTF2().load_binary(str(tmp_path / "head.glb"))
    blob = gltf.binary_blob()
    prim0 = gltf.meshes[0].primitives[0]
    g_pos = _array(gltf, blob, prim0.attributes.POSITION).astype(np.float64)
    g_uv = _array(gltf, blob, prim0.attributes.TEXCOORD_0).astype(np.float64)
    g_tris = np.concatenate([_array(gltf, blob, p.indices).reshape(-1, 3) for p in gltf.meshes[0].primitives])

    stage = Usd.Stage.Open(str(tmp_path / "head.usdc"))
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/Head/Mesh"))
    u_pos = np.asarray(mesh.GetPointsAttr().Get(), dtype=np.float64)
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get())
    corners = np.asarray(mesh.GetFaceVertexIndicesAttr().Get())
    st = np.asarray(UsdGeom.PrimvarsAPI(mesh.GetPrim()).GetPrimvar("st").Get(), dtype=np.float64)
    assert int(np.sum(counts - 2)) == len(g_tris)  # the same triangles, USD's quads fanned

    # Each GLB vertex is a (point, UV) pair; USD has the same pairs at its face corners (and no
    # other): each set's nearest neighbour in the other is within float32's rounding.
    from scipy.spatial import cKDTree

    glb_pairs = np.concatenate([g_pos, g_uv[:, :1], 1.0 - g_uv[:, 1:]], axis=1)  # glTF's v runs down
    usd_pairs = np.concatenate([u_pos[corners], st], axis=1)
    for a, b in ((glb_pairs, usd_pairs), (usd_pairs, glb_pairs)):
        gap, _ = cKDTree(b).query(a)
        assert float(gap.max()) < 1e-5
    # Blend shapes: the morph target's offset at every GLB vertex is the USD shape's at its point.
    from facesynth.render import TexturedMesh

    tm = TexturedMesh.from_template(template)
    split_to_vertex = np.full(len(g_pos), -1)
    for (_, tris, _), p in zip(tm.texture_groups(), gltf.meshes[0].primitives, strict=True):
        split_to_vertex[_array(gltf, blob, p.indices).ravel()] = tm.triangles[tris].ravel()
    ids = np.asarray(UsdGeom.PrimvarsAPI(mesh.GetPrim()).GetPrimvar("facesynth:templateVertex").Get())
    point_of = np.full(template.n_vertices, -1)
    point_of[ids] = np.arange(len(ids))
    g_to_u = point_of[split_to_vertex]
    assert np.all(g_to_u >= 0)
    binding = UsdSkel.BindingAPI(mesh.GetPrim())
    for k, target in enumerate(binding.GetBlendShapeTargetsRel().GetTargets()):
        shape = UsdSkel.BlendShape(stage.GetPrimAtPath(target))
        dense = np.zeros_like(u_pos)
        dense[np.asarray(shape.GetPointIndicesAttr().Get())] = np.asarray(shape.GetOffsetsAttr().Get())
        t = prim0.targets[k]
        delta = _array(gltf, blob, t["POSITION"] if isinstance(t, dict) else t.POSITION).astype(np.float64)
        np.testing.assert_allclose(dense[g_to_u], delta, atol=POSITION_TOL_M)
