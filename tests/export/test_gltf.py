"""glTF export: the Khronos validator accepts the file, and re-importing it gives the subject."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pygltflib
import pytest

from facesynth.animation import Keyframe, Timeline
from facesynth.errors import InputError
from facesynth.export import timeline_motion, timeline_weights, write_glb
from facesynth.export.gltf import CM_TO_M
from facesynth.expression import Subject, blend_vertices, posed_vertices, synthetic_subject, weight_column
from facesynth.template import Template

VALIDATOR = Path(__file__).resolve().parents[2] / "tools" / "gltf-validator"
POSITION_TOL_M = 1e-6  # float32 of positions of tens of centimetres


@pytest.fixture(scope="module")
def subject(template: Template) -> Subject:
    return synthetic_subject(3, template=template, textures=True, texture_size=128)


def _validate(path: Path) -> dict:
    node = shutil.which("node")
    assert node is not None, "node is needed for the glTF validator (scripts/setup.sh installs it)"
    assert (VALIDATOR / "node_modules" / "gltf-validator").is_dir(), "run scripts/setup.sh (npm ci)"
    out = subprocess.run(
        [node, str(VALIDATOR / "validate.mjs"), str(path)],
        check=True,
        capture_output=True,
        text=True,
        timeout=120,
    )
    return json.loads(out.stdout)


def _read(path: Path) -> tuple[pygltflib.GLTF2, bytes]:
    gltf = pygltflib.GLTF2().load_binary(str(path))
    return gltf, gltf.binary_blob()


def _array(gltf: pygltflib.GLTF2, blob: bytes, index: int) -> np.ndarray:
    acc = gltf.accessors[index]
    view = gltf.bufferViews[acc.bufferView]
    dtype = {
        pygltflib.FLOAT: np.float32,
        pygltflib.UNSIGNED_INT: np.uint32,
        pygltflib.UNSIGNED_BYTE: np.uint8,
    }[acc.componentType]
    width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}[acc.type]
    a = np.frombuffer(
        blob, dtype=dtype, count=acc.count * width, offset=view.byteOffset + (acc.byteOffset or 0)
    )
    return a.reshape(acc.count, width) if width > 1 else a


def test_glb_is_valid_and_reimports_to_the_subject(
    tmp_path: Path, subject: Subject, template: Template
) -> None:
    names = [n for n in subject.names if n != subject.neutral]
    timeline = Timeline(
        duration=2.0,
        tracks={
            "blend": [
                Keyframe(0.0, {"neutral": 1.0}),
                Keyframe(1.0, {names[0]: 1.0}),
                Keyframe(2.0, {names[1]: 0.5, "neutral": 0.5}),
            ]
        },
        fps=10.0,
    )
    path = tmp_path / "subject.glb"
    summary = write_glb(path, subject, template, weights_over_time=timeline_weights(timeline, subject))
    report = _validate(path)
    assert report["issues"]["numErrors"] == 0, report["issues"]["messages"][:5]
    assert report["issues"]["numWarnings"] == 0, report["issues"]["messages"][:5]
    assert report["info"]["hasMorphTargets"]
    assert report["info"]["animationCount"] == 1

    gltf, blob = _read(path)
    mesh = gltf.meshes[0]
    assert mesh.extras["targetNames"] == names
    assert summary.targets == tuple(names)
    prim = mesh.primitives[0]
    pos = _array(gltf, blob, prim.attributes.POSITION).astype(np.float64)
    # Map the split vertices back to template vertices through the face indices.
    from facesynth.render import TexturedMesh

    tm = TexturedMesh.from_template(template, subject.expressions[subject.neutral].vertices)
    groups = tm.texture_groups()
    split_to_vertex = np.full(len(pos), -1)
    for (_, tris, _), p in zip(groups, mesh.primitives, strict=True):
        idx = _array(gltf, blob, p.indices).reshape(-1, 3)
        split_to_vertex[idx.ravel()] = tm.triangles[tris].ravel()
    assert np.all(split_to_vertex >= 0)
    neutral = subject.expressions[subject.neutral].vertices
    np.testing.assert_allclose(pos, neutral[split_to_vertex] * CM_TO_M, atol=POSITION_TOL_M)
    for k, name in enumerate(names):
        target = prim.targets[k]
        index = target["POSITION"] if isinstance(target, dict) else target.POSITION
        delta = _array(gltf, blob, index).astype(np.float64)
        expected = subject.expressions[name].vertices[split_to_vertex] * CM_TO_M
        np.testing.assert_allclose(pos + delta, expected, atol=POSITION_TOL_M)
    # The animation at t = 1.5 s is halfway between names[0] and the 50 % blend of names[1].
    anim = gltf.animations[0]
    t = _array(gltf, blob, anim.samplers[0].input)
    w = _array(gltf, blob, anim.samplers[0].output).reshape(len(t), len(names))
    k = int(np.argmin(np.abs(t - 1.5)))
    morph = neutral + sum(w[k, j] * (subject.expressions[n].vertices - neutral) for j, n in enumerate(names))
    state = timeline.sample(float(t[k]))
    total = sum(state.weights.values())
    ref = blend_vertices(subject, np.array([state.weights.get(n, 0.0) / total for n in subject.names]))
    np.testing.assert_allclose(morph, ref, atol=1e-4)


def test_bad_animation_input(tmp_path: Path, subject: Subject, template: Template) -> None:
    with pytest.raises(InputError, match="unknown expression"):
        write_glb(
            tmp_path / "x.glb",
            subject,
            template,
            weights_over_time=(np.array([0.0, 1.0]), {"nobody": np.zeros(2)}),
        )
    with pytest.raises(InputError, match="increasing"):
        write_glb(tmp_path / "x.glb", subject, template, weights_over_time=(np.array([1.0, 0.0]), {}))
    assert not (tmp_path / "x.glb").exists()


def test_a_gltf_name_gives_json_and_its_buffer(tmp_path: Path, subject: Subject, template: Template) -> None:
    glb = write_glb(tmp_path / "a.glb", subject, template)
    path = tmp_path / "subject.gltf"
    summary = write_glb(path, subject, template)
    assert json.loads(path.read_text())["buffers"][0]["uri"] == "subject.bin"
    assert (tmp_path / "subject.bin").is_file()
    report = _validate(path)
    assert report["issues"]["numErrors"] == 0, report["issues"]["messages"][:5]
    assert report["issues"]["numWarnings"] == 0, report["issues"]["messages"][:5]
    # The same model: the JSON's buffer holds what the GLB's binary chunk holds.
    _, blob = _read(tmp_path / "a.glb")
    assert (tmp_path / "subject.bin").read_bytes() == blob
    assert summary.vertices == glb.vertices
    with pytest.raises(InputError, match=r"\.glb or \.gltf"):
        write_glb(tmp_path / "subject.obj", subject, template)


def _image(gltf: pygltflib.GLTF2, blob: bytes, material: int) -> np.ndarray:
    import io

    from PIL import Image

    info = gltf.materials[material].pbrMetallicRoughness.baseColorTexture
    view = gltf.bufferViews[gltf.images[gltf.textures[info.index].source].bufferView]
    data = blob[view.byteOffset : view.byteOffset + view.byteLength]
    return np.asarray(Image.open(io.BytesIO(data)), dtype=np.float64) / 255.0


def test_each_expression_has_its_textures_as_a_material_variant(
    tmp_path: Path, subject: Subject, template: Template
) -> None:
    """KHR_materials_variants: variant "happy" draws every material with happy's own pictures;
    an expression whose pictures are the neutral's maps to the neutral's materials."""
    from dataclasses import replace

    happy = subject.expressions["happy"]
    tinted = {m: np.clip(t * np.float32(0.8) + np.float32(0.1), 0, 1) for m, t in happy.textures.items()}
    exprs = dict(subject.expressions)
    exprs["happy"] = replace(happy, textures=tinted)
    two = Subject(subject.name, exprs, subject.neutral)
    path = tmp_path / "variants.glb"
    summary = write_glb(path, two, template)
    assert summary.variants == tuple(two.names)
    report = _validate(path)
    assert report["issues"]["numErrors"] == 0, report["issues"]["messages"][:5]
    assert report["issues"]["numWarnings"] == 0, report["issues"]["messages"][:5]

    gltf, blob = _read(path)
    assert gltf.extensionsUsed == ["KHR_materials_variants"]
    names = [v["name"] for v in gltf.extensions["KHR_materials_variants"]["variants"]]
    assert names == two.names
    v_happy, v_sad = names.index("happy"), names.index("sad")
    for prim in gltf.meshes[0].primitives:
        mappings = prim.extensions["KHR_materials_variants"]["mappings"]
        chosen = {v: m["material"] for m in mappings for v in m["variants"]}
        assert set(chosen) == set(range(len(names)))
        assert chosen[0] == prim.material  # the neutral is the default
        assert chosen[v_sad] == prim.material  # sad wears the neutral's (shared) pictures
        own = gltf.materials[prim.material].name
        picture = tinted.get(own, tinted.get(""))
        if picture is None:
            continue
        assert chosen[v_happy] != prim.material
        np.testing.assert_allclose(_image(gltf, blob, chosen[v_happy]), picture, atol=0.6 / 255)
    # Without variants: the neutral's pictures only, no extension.
    plain = write_glb(tmp_path / "plain.glb", two, template, variants=False)
    assert plain.variants == ()
    assert _read(tmp_path / "plain.glb")[0].extensionsUsed == []
    assert plain.bytes < summary.bytes


def posed_at(timeline: Timeline, t: float, subject: Subject, groups: dict) -> np.ndarray:
    """(V, 3) facesynth's own pose of ``timeline`` at ``t``: blend, gaze and head pose."""
    state = timeline.sample(t)
    return posed_vertices(
        subject,
        weight_column(subject, state.weights),
        gaze_deg=(float(state.gaze_deg[0]), float(state.gaze_deg[1])),
        rigid_groups=groups,
        head_pose=(state.rotation_deg, state.translation),
    )


def _trs(translation: np.ndarray, quaternion: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    m = np.eye(4)
    m[:3, :3] = Rotation.from_quat(quaternion).as_matrix()
    m[:3, 3] = translation
    return m


def test_head_pose_and_gaze_are_the_skins_joint_animation(
    tmp_path: Path, subject: Subject, template: Template
) -> None:
    """The GLB's skin (head and eye joints) played at every sample, with the morph weights, puts
    every vertex where facesynth's own renderer does for the timeline's blend, head pose and gaze."""
    names = [n for n in subject.names if n != subject.neutral]
    timeline = Timeline(
        duration=2.0,
        tracks={
            "blend": [Keyframe(0.0, {"neutral": 1.0}), Keyframe(2.0, {names[0]: 1.0})],
            "pose": [
                Keyframe(0.0, {"rotation_deg": [0, 0, 0], "translation": [0, 0, 0]}),
                Keyframe(1.0, {"rotation_deg": [25, -10, 5], "translation": [1, 0.5, -2]}),
                Keyframe(2.0, {"rotation_deg": [-30, 8, 0], "translation": [0, 0, 0]}),
            ],
            "gaze": [Keyframe(0.0, [0, 0]), Keyframe(2.0, [20, -12])],
        },
        fps=5.0,
    )
    path = tmp_path / "posed.glb"
    write_glb(
        path,
        subject,
        template,
        weights_over_time=timeline_weights(timeline, subject),
        motion=timeline_motion(timeline),
        variants=False,
    )
    report = _validate(path)
    assert report["issues"]["numErrors"] == 0, report["issues"]["messages"][:5]
    assert report["issues"]["numWarnings"] == 0, report["issues"]["messages"][:5]

    gltf, blob = _read(path)
    skin = gltf.skins[0]
    assert [gltf.nodes[j].name for j in skin.joints] == ["head", "eye_left", "eye_right"]
    assert gltf.nodes[0].skin == 0
    assert gltf.nodes[0].translation is None
    prim = gltf.meshes[0].primitives[0]
    pos = _array(gltf, blob, prim.attributes.POSITION).astype(np.float64)
    joint = _array(gltf, blob, prim.attributes.JOINTS_0)[:, 0]
    ibm = _array(gltf, blob, skin.inverseBindMatrices).reshape(-1, 4, 4).transpose(0, 2, 1)
    deltas = []
    for target in prim.targets:
        index = target["POSITION"] if isinstance(target, dict) else target.POSITION
        deltas.append(_array(gltf, blob, index).astype(np.float64))
    # What each sampler says at sample k, by (node, path).
    anim = gltf.animations[0]
    track = {}
    for ch in anim.channels:
        sampler = anim.samplers[ch.sampler]
        track[ch.target.node, ch.target.path] = _array(gltf, blob, sampler.output)
    times = _array(gltf, blob, anim.samplers[0].input)
    assert len(times) == 11

    from facesynth.render import TexturedMesh

    tm = TexturedMesh.from_template(template, subject.expressions[subject.neutral].vertices)
    split_to_vertex = np.full(len(pos), -1)
    for (_, tris, _), p in zip(tm.texture_groups(), gltf.meshes[0].primitives, strict=True):
        split_to_vertex[_array(gltf, blob, p.indices).ravel()] = tm.triangles[tris].ravel()
    eyes = np.asarray(template.rigid_groups["eye_left"])
    assert np.all(joint[np.isin(split_to_vertex, eyes)] == 1)
    groups = dict(template.rigid_groups)
    worst = 0.0
    for k in (3, 5, 7, 10):
        w = track[0, "weights"].reshape(len(times), len(names))[k]
        morphed = pos + sum(w[j] * deltas[j] for j in range(len(names)))
        head = _trs(track[1, "translation"].reshape(-1, 3)[k], track[1, "rotation"].reshape(-1, 4)[k])
        world = [head]
        for node in (2, 3):
            local = _trs(
                track[node, "translation"].reshape(-1, 3)[k], track[node, "rotation"].reshape(-1, 4)[k]
            )
            world.append(head @ local)
        skinned = np.empty_like(morphed)
        for j in range(3):
            sel = joint == j
            m = world[j] @ ibm[j]
            skinned[sel] = morphed[sel] @ m[:3, :3].T + m[:3, 3]
        expected = posed_at(timeline, float(times[k]), subject, groups)
        err = np.abs(skinned - expected[split_to_vertex] * CM_TO_M).max()
        worst = max(worst, float(err))
    assert worst < 20 * POSITION_TOL_M, worst  # float32 through four transforms
    # No motion: the joints rest where they bind, so the skin changes nothing.
    still = tmp_path / "still.glb"
    write_glb(still, subject, template, variants=False)
    g2, b2 = _read(still)
    assert g2.animations == []
    ibm_head = _array(g2, b2, g2.skins[0].inverseBindMatrices).reshape(-1, 16)[0]
    np.testing.assert_allclose(np.asarray(g2.nodes[1].translation), -ibm_head[12:15], atol=1e-6)


def test_a_rigs_52_arkit_shapes_are_morph_targets_after_the_expressions(
    tmp_path: Path, subject: Subject, template: Template
) -> None:
    """The person's rig goes into the GLB as 52 morph targets named as ARKit names them, after
    the expressions'; each makes the rig's shape (jawOpen: the jaw; eyeLookUpLeft: the left
    eyeball turned up, as a straight-line displacement), and an animation keeps them at 0."""
    from facesynth.render import TexturedMesh
    from facesynth.rig import ARKIT_NAMES, build_rig

    rig = build_rig(template, subject, correct=False).rig
    extra = rig.arkit_deltas()
    names = [n for n in subject.names if n != subject.neutral]
    times = np.array([0.0, 1.0])
    path = tmp_path / "rig.glb"
    summary = write_glb(
        path,
        subject,
        template,
        weights_over_time=(times, {names[0]: np.array([0.0, 1.0])}),
        extra_targets=extra,
    )
    report = _validate(path)
    assert report["issues"]["numErrors"] == 0, report["issues"]["messages"][:5]
    assert summary.targets == (*names, *ARKIT_NAMES)
    gltf, blob = _read(path)
    prim = gltf.meshes[0].primitives[0]
    assert gltf.meshes[0].extras["targetNames"] == [*names, *ARKIT_NAMES]
    tm = TexturedMesh.from_template(template, subject.expressions[subject.neutral].vertices)
    split_to_vertex = np.full(int(gltf.accessors[prim.attributes.POSITION].count), -1)
    for (_, tris, _), p in zip(tm.texture_groups(), gltf.meshes[0].primitives, strict=True):
        split_to_vertex[_array(gltf, blob, p.indices).ravel()] = tm.triangles[tris].ravel()
    for name in ("jawOpen", "eyeLookUpLeft", "cheekPuff"):
        target = prim.targets[len(names) + ARKIT_NAMES.index(name)]
        index = target["POSITION"] if isinstance(target, dict) else target.POSITION
        delta = _array(gltf, blob, index).astype(np.float64)
        np.testing.assert_allclose(delta, extra[name][split_to_vertex] * CM_TO_M, atol=POSITION_TOL_M)
        assert np.abs(delta).max() > 1e-4, name  # each moves something
    up = extra["eyeLookUpLeft"]
    left = template.rigid_groups["eye_left"]
    assert up[left, 1].max() > 0.2  # the eyeball's front went up by millimetres
    np.testing.assert_array_equal(extra["tongueOut"], 0.0)  # no tongue shape assigned
    anim = gltf.animations[0]
    w = _array(gltf, blob, anim.samplers[0].output).reshape(2, len(names) + 52)
    np.testing.assert_array_equal(w[:, len(names) :], 0.0)
    with pytest.raises(InputError, match="also an expression's name"):
        write_glb(tmp_path / "x.glb", subject, template, extra_targets={names[0]: extra["jawOpen"]})
