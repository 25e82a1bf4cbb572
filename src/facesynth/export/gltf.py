"""glTF 2.0 binary (``.glb``) export of a Subject: the neutral as the base mesh, every other
expression as a named morph target, the textures, and optionally a timeline as an animation of
the morph weights.

What viewers get (glTF 2.0 specification, Khronos 2017, §3.7.2.2 morph targets, §3.11
animations):

* one mesh with one primitive per material (skin, back of the head, teeth, gums and tongue,
  eyes), each with its texture embedded as PNG; ICT's transparent overlay shells and its lash
  cards (made for an alpha texture the kit lacks) are left out;
* vertices split where the template's UVs have seams (glTF attributes are per vertex), so the
  written vertex count exceeds the template's; ``extras.template_vertex`` is not written (it
  would double the file), but the split is deterministic: the first occurrence order of
  (vertex, uv) pairs over the template's triangles;
* a morph target per non-neutral expression holding ``POSITION`` and ``NORMAL`` offsets from the
  neutral; its name in ``mesh.extras.targetNames`` (read by three.js, Blender, Babylon.js);
* a blend of the paper (§4) with weights ``w`` over expressions is the neutral plus
  ``sum_i w_i (E_i - N)`` when the weights sum to 1, exactly what morph weights ``w_i`` produce;
* every expression's own textures as a material variant (``KHR_materials_variants``, read by
  Blender's importer, three.js's ``GLTFLoader`` with the variants plug-in of its examples,
  Babylon.js and model-viewer): variant ``smile`` draws the mesh with the smile's photographs,
  the default materials are the neutral's. A morph target cannot change a texture, so a viewer
  that plays the smile's morph target selects the smile's variant with it (or, for blends
  between expressions, mixes the variants' textures itself); identical pictures are stored once.

* a skin of three joints, ``head`` (at the centre of the neutral's face, the point a head pose
  turns about) and its children ``eye_left`` and ``eye_right`` (at the eyeballs' centres), every
  eyeball vertex bound to its eye and every other vertex to the head: Blender imports it as an
  armature whose bones turn the head and the eyes; with a timeline, its head pose and gaze are
  node animations of the joints (rotation and translation), sampled with the morph weights so
  that each sample is exactly facesynth's own pose (:func:`facesynth.expression.posed_vertices`).

Coordinates: the template's centimetres are scaled to metres (glTF's unit); +y up and the face
looking toward +z are glTF's conventions already. Texture coordinates: glTF's v runs down, so
``v_gltf = 1 - v``; ICT's UDIM tiles are shifted back to [0, 1] per material.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from facesynth.errors import InputError
from facesynth.expression import Subject, gaze_rotation, head_pose_rotation, pose_centre
from facesynth.fileio import atomic_write_bytes
from facesynth.images import encode_image
from facesynth.render import TexturedMesh
from facesynth.template import Template, vertex_normals
from facesynth.typing import F64

__all__ = [
    "CM_TO_M",
    "EYE_JOINTS",
    "GlbSummary",
    "HeadMotion",
    "timeline_motion",
    "timeline_weights",
    "write_glb",
]

CM_TO_M = 0.01
VARIANTS = "KHR_materials_variants"
# The skin's joints below the head: the template's rigid groups that turn for the gaze.
EYE_JOINTS = ("eye_left", "eye_right")


@dataclass(frozen=True)
class HeadMotion:
    """A timeline's head pose and gaze, sampled (§5).

    Attributes:
        times: (F,) seconds, increasing.
        rotation_deg: (F, 3) head yaw, pitch, roll (:func:`facesynth.expression.head_pose_rotation`)
            about the centre of the face.
        translation: (F, 3) head translation, centimetres.
        gaze_deg: (F, 2) eye yaw, pitch (:func:`facesynth.expression.gaze_rotation`).
    """

    times: F64
    rotation_deg: F64
    translation: F64
    gaze_deg: F64

    def __post_init__(self) -> None:
        n = len(self.times)
        shapes = {"rotation_deg": (n, 3), "translation": (n, 3), "gaze_deg": (n, 2)}
        for name, shape in shapes.items():
            if np.shape(getattr(self, name)) != shape:
                raise InputError(
                    f"HeadMotion.{name}: expected shape {shape}, got {np.shape(getattr(self, name))}"
                )


@dataclass(frozen=True)
class GlbSummary:
    """What was written: vertex count after seam splitting, primitives, morph targets, frames,
    size, material variants (expression names; empty when only one texture set was written)."""

    path: str
    vertices: int
    primitives: int
    targets: tuple[str, ...]
    animation_frames: int
    bytes: int
    variants: tuple[str, ...] = ()


@dataclass(frozen=True)
class SkinRest:
    """Where the skin's joints rest (centimetres): the head at the neutral face's centre, each
    eye at its eyeball's centre (:data:`EYE_JOINTS` the template has)."""

    eye_names: tuple[str, ...]
    head: F64
    eyes: tuple[F64, ...]

    @classmethod
    def of(cls, neutral: F64, template: Template) -> SkinRest:
        names = tuple(n for n in EYE_JOINTS if n in template.rigid_groups)
        eyes = tuple(neutral[np.asarray(template.rigid_groups[n])].mean(axis=0) for n in names)
        return cls(names, pose_centre(neutral), eyes)

    def local_translations_m(self) -> F64:
        """(1 + eyes, 3) each joint's rest translation relative to its parent, metres."""
        out: F64 = np.stack([self.head, *(e - self.head for e in self.eyes)]) * CM_TO_M
        return out


def animation_samples(
    subject: Subject,
    weights_over_time: tuple[F64, Mapping[str, F64]] | None,
    motion: HeadMotion | None,
    extra_names: Sequence[str] = (),
) -> tuple[F64, F64] | None:
    """The animation's ``(times (F,) seconds, (F, E-1) morph weights of the non-neutral
    expressions)``, checked, or None without either; weights 0 where only ``motion`` is given.
    ``extra_names``: more morph targets ``weights_over_time`` may name (their weights are
    :func:`extra_samples`')."""
    if weights_over_time is None and motion is None:
        return None
    others = [n for n in subject.names if n != subject.neutral]
    if weights_over_time is not None:
        times, w = weights_over_time
        t = np.asarray(times, dtype=np.float64)
        if t.ndim != 1 or len(t) < 2 or np.any(np.diff(t) <= 0):
            raise InputError("weights_over_time: times must be 2 or more increasing seconds")
        unknown = set(w) - set(subject.names) - set(extra_names)
        if unknown:
            raise InputError(f"weights_over_time: unknown expression(s) {sorted(unknown)}")
    else:
        assert motion is not None
        t = np.asarray(motion.times, dtype=np.float64)
        w = {}
    if motion is not None:
        motion_t = np.asarray(motion.times, dtype=np.float64)
        if motion_t.shape != t.shape or not np.allclose(motion_t, t):
            raise InputError("motion: its times must be weights_over_time's")
        if motion_t.ndim != 1 or len(motion_t) < 2 or np.any(np.diff(motion_t) <= 0):
            raise InputError("motion: times must be 2 or more increasing seconds")
    return t, _columns(w, others, len(t))


def _columns(w: Mapping[str, F64], names: Sequence[str], n: int) -> F64:
    """(n, len(names)) the weights of ``names`` over ``n`` samples (0 where not given)."""
    matrix = np.zeros((n, len(names)))
    for j, name in enumerate(names):
        if name in w:
            col = np.asarray(w[name], dtype=np.float64)
            if col.shape != (n,) or not np.all(np.isfinite(col)):
                raise InputError(f"weights_over_time[{name!r}]: expected {n} finite weights")
            matrix[:, j] = col
    return matrix


def write_glb(
    path: str | os.PathLike[str],
    subject: Subject,
    template: Template,
    *,
    weights_over_time: tuple[F64, Mapping[str, F64]] | None = None,
    motion: HeadMotion | None = None,
    variants: bool = True,
    progress: Callable[[str, int, int], None] | None = None,
    extra_targets: Mapping[str, F64] | None = None,
) -> GlbSummary:
    """Write ``subject`` as glTF 2.0 (atomically): binary ``.glb``, or ``.gltf`` JSON with its
    buffer in ``NAME.bin`` beside it, by the name given.

    Args:
        path: the file to write; its suffix must be ``.glb`` or ``.gltf``.
        subject: expressions in the template's topology; the neutral's textures are used
            (material name -> image; a single ``""`` texture serves every material).
        template: their topology, UVs and materials.
        weights_over_time: optional ``(times (F,) seconds, expression -> (F,) weights)``: an
            animation of the morph weights (e.g. :func:`timeline_weights`); linear between
            samples. Weights of the neutral are implied (one minus the others' share).
        motion: optional head pose and gaze (e.g. :func:`timeline_motion`), written as node
            animations of the skin's joints; its times must be ``weights_over_time``'s when
            both are given.
        variants: each expression's textures as a material variant (``KHR_materials_variants``,
            variant names = expression names, the neutral's the default materials); off: the
            neutral's textures only.
        progress: called as ``progress(label, done, total)`` while the textures are encoded.
        extra_targets: more morph targets after the expressions': name -> (V, 3) displacement
            from the neutral in centimetres (a personal rig's 52 ARKit shapes,
            :meth:`facesynth.rig.PersonalRig.arkit_deltas`); ``weights_over_time`` may name
            them (a Live Link Face take), else their weight is 0 throughout.

    Raises:
        InputError: a bad suffix, a subject that is not the template's topology, an extra
            target of another shape or named as an expression.
    """
    import pygltflib as g

    if Path(path).suffix.lower() not in (".glb", ".gltf"):
        raise InputError(f"path: expected a .glb or .gltf file name, got {Path(path).name!r}")
    neutral = subject.expressions[subject.neutral]
    if neutral.vertices.shape != template.vertices.shape:
        raise InputError(
            f"subject: expressions have {neutral.vertices.shape[0]} vertices, "
            f"the template {template.n_vertices}"
        )
    others = [n for n in subject.names if n != subject.neutral]
    extra = dict(extra_targets or {})
    for name, d in extra.items():
        if name in subject.names:
            raise InputError(f"extra_targets: {name!r} is also an expression's name")
        if np.shape(d) != neutral.vertices.shape or not np.all(np.isfinite(d)):
            raise InputError(
                f"extra_targets[{name!r}]: expected finite ({template.n_vertices}, 3) displacements"
            )
    mesh = TexturedMesh.from_template(template, neutral.vertices)
    groups = mesh.texture_groups()
    tex = neutral.textures
    split = mesh.split_corners()
    split_v, split_index = split.vertex, split.triangles
    uv_gltf = np.stack([split.uv[:, 0], 1.0 - split.uv[:, 1]], axis=1).astype(np.float32)

    base_n = vertex_normals(neutral.vertices, template.triangles.astype(np.int32))
    positions = (neutral.vertices[split_v] * CM_TO_M).astype(np.float32)
    normals = base_n[split_v].astype(np.float32)
    blobs: list[bytes] = []
    views: list[g.BufferView] = []
    accessors: list[g.Accessor] = []
    offset = 0

    def add(data: bytes, target: int | None = None) -> int:
        nonlocal offset
        pad = (-offset) % 4
        if pad:
            blobs.append(b"\0" * pad)
            offset += pad
        blobs.append(data)
        views.append(g.BufferView(buffer=0, byteOffset=offset, byteLength=len(data), target=target))
        offset += len(data)
        return len(views) - 1

    def accessor(
        a: NDArray[Any], kind: str, *, target: int | None = g.ARRAY_BUFFER, bounds: bool = False
    ) -> int:
        ctype = {
            np.dtype(np.float32): g.FLOAT,
            np.dtype(np.uint32): g.UNSIGNED_INT,
            np.dtype(np.uint8): g.UNSIGNED_BYTE,
        }[a.dtype]
        view = add(np.ascontiguousarray(a).tobytes(), target)
        acc = g.Accessor(bufferView=view, componentType=ctype, count=len(a), type=kind)
        if bounds:
            acc.min = np.asarray(a.min(axis=0), dtype=float).reshape(-1).tolist()
            acc.max = np.asarray(a.max(axis=0), dtype=float).reshape(-1).tolist()
        accessors.append(acc)
        return len(accessors) - 1

    pos_acc = accessor(positions, g.VEC3, bounds=True)
    nrm_acc = accessor(normals, g.VEC3)
    uv_acc = accessor(uv_gltf, g.VEC2)
    target_accs = []
    moved = [subject.expressions[n].vertices for n in others]
    moved += [neutral.vertices + np.asarray(d, dtype=np.float64) for d in extra.values()]
    for vertices in moved:
        d_pos = ((vertices - neutral.vertices)[split_v] * CM_TO_M).astype(np.float32)
        n_ex = vertex_normals(vertices, template.triangles.astype(np.int32))
        d_nrm = (n_ex - base_n)[split_v].astype(np.float32)
        target_accs.append(
            {"POSITION": accessor(d_pos, g.VEC3, bounds=True), "NORMAL": accessor(d_nrm, g.VEC3)}
        )

    # The skin (glTF §3.7.3): every vertex bound with weight 1 to one joint, the eyeballs to
    # their eyes, the rest to the head.
    rest = SkinRest.of(neutral.vertices, template)
    eye_names = list(rest.eye_names)
    joint_of = np.zeros(template.n_vertices, dtype=np.uint8)
    for k, name in enumerate(eye_names):
        joint_of[np.asarray(template.rigid_groups[name])] = k + 1
    joints = np.zeros((len(split_v), 4), dtype=np.uint8)
    joints[:, 0] = joint_of[split_v]
    joint_weights = np.zeros((len(split_v), 4), dtype=np.float32)
    joint_weights[:, 0] = 1.0
    joints_acc = accessor(joints, g.VEC4)
    joint_weights_acc = accessor(joint_weights, g.VEC4)

    n_pictures = len(groups) * max(1, len(subject.names) if variants else 1)
    encoded = 0

    images, textures, materials, primitives = [], [], [], []
    texture_of: dict[bytes, int] = {}  # a picture's PNG digest -> its texture index
    material_of: dict[tuple[str, bytes | None], int] = {}  # (material, digest) -> its index

    png_of: dict[int, bytes] = {}  # id(picture) -> its PNG (one picture may serve materials)

    def material_for(name: str, label: str, picture: NDArray[np.floating] | None) -> int:
        nonlocal encoded
        png = None
        if picture is not None:
            if id(picture) not in png_of:
                png_of[id(picture)] = encode_image(picture)
            png = png_of[id(picture)]
        digest = hashlib.sha1(png).digest() if png is not None else None
        if (name, digest) in material_of:  # the same picture on the same material: one material
            return material_of[name, digest]
        material = g.Material(name=label, doubleSided=False)
        material.pbrMetallicRoughness = g.PbrMetallicRoughness(metallicFactor=0.0, roughnessFactor=0.8)
        if png is not None and digest is not None:
            if digest not in texture_of:
                encoded += 1
                if progress is not None:
                    progress(label, min(encoded, n_pictures), n_pictures)
                images.append(g.Image(bufferView=add(png), mimeType="image/png", name=f"{label}.png"))
                textures.append(g.Texture(source=len(images) - 1, sampler=0))
                texture_of[digest] = len(textures) - 1
            material.pbrMetallicRoughness.baseColorTexture = g.TextureInfo(index=texture_of[digest])
        materials.append(material)
        material_of[name, digest] = len(materials) - 1
        return len(materials) - 1

    # One material variant per expression (KHR_materials_variants): the same mesh drawn with
    # each expression's own photographs, so the smile's morph target can show the smile's teeth.
    variant_names = [n for n in subject.names if subject.expressions[n].textures] if variants else []
    if len(variant_names) < 2:
        variant_names = []
    for name, tris, _ in groups:
        default = material_for(name, name, tex.get(name, tex.get("")))
        mappings: dict[int, list[int]] = {default: [0]} if variant_names else {}
        for v, expr in enumerate(variant_names):
            if v == 0:
                continue
            own = subject.expressions[expr].textures
            picture = own.get(name, own.get(""))
            mine = default if picture is None else material_for(name, f"{name} ({expr})", picture)
            mappings.setdefault(mine, []).append(v)
        idx = split_index[tris].astype(np.uint32).reshape(-1)
        idx_acc = accessor(idx, g.SCALAR, target=g.ELEMENT_ARRAY_BUFFER)
        primitive = g.Primitive(
            attributes=g.Attributes(
                POSITION=pos_acc,
                NORMAL=nrm_acc,
                TEXCOORD_0=uv_acc,
                JOINTS_0=joints_acc,
                WEIGHTS_0=joint_weights_acc,
            ),
            indices=idx_acc,
            material=default,
            targets=[g.Attributes(**t) for t in target_accs] if target_accs else None,
        )
        if mappings:
            primitive.extensions = {
                VARIANTS: {"mappings": [{"material": m, "variants": vs} for m, vs in mappings.items()]}
            }
        primitives.append(primitive)
    target_names = [*others, *extra]
    gmesh = g.Mesh(
        name=subject.name, primitives=primitives, weights=[0.0] * len(target_names) if target_names else None
    )
    if target_names:
        gmesh.extras = {"targetNames": target_names}
    # Nodes: 0 the skinned mesh (a root without a transform, as glTF asks of skinned meshes),
    # 1 the head joint, then its eye joints.
    head_node = 1
    eye_nodes = list(range(2, 2 + len(eye_names)))
    local = rest.local_translations_m()
    nodes = [
        g.Node(mesh=0, skin=0, name=subject.name),
        g.Node(name="head", translation=local[0].tolist(), children=eye_nodes or None),
        *(g.Node(name=name, translation=t.tolist()) for name, t in zip(eye_names, local[1:], strict=True)),
    ]
    inverse_bind = np.zeros((1 + len(eye_names), 16), dtype=np.float32)
    for k, centre in enumerate([rest.head, *rest.eyes]):
        m = np.eye(4)
        m[:3, 3] = -centre * CM_TO_M
        inverse_bind[k] = m.T.reshape(-1)  # glTF matrices are column-major
    ibm_acc = accessor(inverse_bind, g.MAT4, target=None)
    skin = g.Skin(
        name="head", inverseBindMatrices=ibm_acc, joints=[head_node, *eye_nodes], skeleton=head_node
    )

    animations = []
    samplers: list[g.AnimationSampler] = []
    channels: list[g.AnimationChannel] = []
    values_kind = {"weights": g.SCALAR, "translation": g.VEC3, "rotation": g.VEC4}
    if weights_over_time is not None and not others and not extra:
        raise InputError("weights_over_time: the subject has no expression besides the neutral to animate")
    samples = animation_samples(subject, weights_over_time, motion, tuple(extra))
    frames = 0 if samples is None else len(samples[0])
    if samples is not None:
        times_s, matrix = samples
        t_acc = accessor(times_s.astype(np.float32), g.SCALAR, target=None, bounds=True)

        def channel(node: int, path: str, values: NDArray[Any]) -> None:
            out = accessor(np.ascontiguousarray(values, dtype=np.float32), values_kind[path], target=None)
            samplers.append(g.AnimationSampler(input=t_acc, output=out, interpolation="LINEAR"))
            target = g.AnimationChannelTarget(node=node, path=path)
            channels.append(g.AnimationChannel(sampler=len(samplers) - 1, target=target))

        if weights_over_time is not None:
            # Every morph target has a weight in every sample (the extra targets' 0 unless
            # weights_over_time names them).
            assert weights_over_time is not None
            full = np.concatenate([matrix, _columns(weights_over_time[1], list(extra), len(matrix))], axis=1)
            channel(0, "weights", full.reshape(-1))
        if motion is not None:
            others_v = [subject.expressions[n].vertices for n in others]
            for path_name, node, values in _joint_tracks(
                motion, matrix, others_v, neutral.vertices, template, eye_names
            ):
                joint_node = head_node if node == "head" else eye_nodes[eye_names.index(node)]
                channel(joint_node, path_name, values)
    if channels:
        animations.append(g.Animation(name="timeline", samplers=samplers, channels=channels))
    blob = b"".join(blobs)
    blob += b"\0" * ((-len(blob)) % 4)
    gltf = g.GLTF2(
        asset=g.Asset(version="2.0", generator="facesynth"),
        scene=0,
        scenes=[g.Scene(nodes=[0, head_node])],
        nodes=nodes,
        skins=[skin],
        meshes=[gmesh],
        materials=materials,
        textures=textures,
        images=images,
        samplers=[
            g.Sampler(
                magFilter=g.LINEAR,
                minFilter=g.LINEAR_MIPMAP_LINEAR,
                wrapS=g.CLAMP_TO_EDGE,
                wrapT=g.CLAMP_TO_EDGE,
            )
        ],
        accessors=accessors,
        bufferViews=views,
        buffers=[g.Buffer(byteLength=len(blob))],
        animations=animations,
    )
    if variant_names:
        gltf.extensionsUsed = [VARIANTS]
        gltf.extensions = {VARIANTS: {"variants": [{"name": n} for n in variant_names]}}
    out = Path(path)
    if out.suffix.lower() == ".gltf":
        # JSON beside its binary buffer (NAME.bin, written first: the JSON never names a missing
        # file); the textures stay in the buffer, as a .glb's do.
        bin_path = out.with_suffix(".bin")
        gltf.buffers[0].uri = bin_path.name
        atomic_write_bytes(bin_path, blob)
        text = gltf.to_json(indent=1).encode("utf-8")
        atomic_write_bytes(out, text)
        size = len(text) + len(blob)
    else:
        gltf.set_binary_blob(blob)
        data = b"".join(gltf.save_to_bytes())
        atomic_write_bytes(out, data)
        size = len(data)
    return GlbSummary(
        str(path), len(split_v), len(primitives), tuple(target_names), frames, size, tuple(variant_names)
    )


def _joint_tracks(
    motion: HeadMotion,
    weights: F64,
    others: list[F64],
    neutral: F64,
    template: Template,
    eye_names: list[str],
) -> list[tuple[str, str, F64]]:
    """(path, joint, (F, 3|4) values) of the head's and the eyes' translations and rotations
    (quaternions x, y, z, w) such that the skinned, morphed mesh at every sample is
    :func:`facesynth.expression.posed_vertices` of the same weights, gaze and head pose.

    The pose turns about the centre of the *blended* face and the eyes about the blended
    eyeballs' centres, which the morph weights move (linearly: a centre is a mean of vertices);
    the joints rest at the neutral's. With joint rest points ``c0`` (head) and ``e0`` (eye), head
    rotation ``R``, gaze rotation ``G``, translation ``t`` and blended centres ``c``, ``e``: the
    head joint's translation is ``R (c0 - c) + c + t`` and an eye's (in the head's frame)
    ``e - c0 + G (e0 - e)``.
    """
    from scipy.spatial.transform import Rotation

    def centres(fn: Callable[[F64], F64]) -> F64:
        c0 = fn(neutral)
        if not others:
            return np.repeat(c0[None], len(weights), axis=0)
        deltas = np.stack([fn(v) - c0 for v in others])  # (E-1, 3)
        out: F64 = c0 + weights @ deltas
        return out

    head_c0 = pose_centre(neutral)
    head_c = centres(pose_centre)
    R = np.stack([head_pose_rotation(r) for r in motion.rotation_deg])
    head_t = np.einsum("fij,fj->fi", R, head_c0 - head_c) + head_c + motion.translation
    tracks = [
        ("translation", "head", head_t * CM_TO_M),
        ("rotation", "head", _continuous(Rotation.from_matrix(R).as_quat())),
    ]
    G = np.stack([gaze_rotation(float(y), float(p)) for y, p in motion.gaze_deg])
    gaze_q = _continuous(Rotation.from_matrix(G).as_quat())
    for name in eye_names:
        ids = np.asarray(template.rigid_groups[name])
        e0 = neutral[ids].mean(axis=0)
        e = centres(lambda v, ids=ids: v[ids].mean(axis=0))  # type: ignore[misc]
        eye_t = e - head_c0 + np.einsum("fij,fj->fi", G, e0 - e)
        tracks += [("translation", name, eye_t * CM_TO_M), ("rotation", name, gaze_q)]
    return tracks


def _continuous(q: F64) -> F64:
    """(F, 4) quaternions with signs chosen so that neighbours are on the same side: linear
    (slerp) interpolation then takes the short way."""
    out = q.copy()
    for k in range(1, len(out)):
        if np.dot(out[k], out[k - 1]) < 0:
            out[k] = -out[k]
    return out


def timeline_motion(timeline: object, fps: float | None = None) -> HeadMotion:
    """Sample a :class:`facesynth.animation.Timeline`'s pose and gaze tracks (at the frame
    times :func:`timeline_weights` uses, so the two go into one animation)."""
    from facesynth.animation.timeline import Timeline

    if not isinstance(timeline, Timeline):
        raise InputError("timeline: expected a facesynth Timeline")
    times = timeline.frame_times(fps)
    states = [timeline.sample(float(t)) for t in times]
    return HeadMotion(
        times=np.asarray(times, dtype=np.float64),
        rotation_deg=np.array([s.rotation_deg for s in states], dtype=np.float64).reshape(-1, 3),
        translation=np.array([s.translation for s in states], dtype=np.float64).reshape(-1, 3),
        gaze_deg=np.array([s.gaze_deg for s in states], dtype=np.float64).reshape(-1, 2),
    )


def timeline_weights(
    timeline: object, subject: Subject, fps: float | None = None
) -> tuple[F64, dict[str, F64]]:
    """Sample a :class:`facesynth.animation.Timeline`'s blend track as morph weights over time.

    Each frame's blend weights are normalised to sum to 1 (the paper's blends are affine); the
    neutral's share is implied by the others'. A rig track's ARKit weights come as they are,
    by their names (the rig's morph targets, ``write_glb(extra_targets=...)``).
    """
    from facesynth.animation.timeline import Timeline
    from facesynth.rig.arkit import ARKIT_NAMES

    if not isinstance(timeline, Timeline):
        raise InputError("timeline: expected a facesynth Timeline")
    times = timeline.frame_times(fps)
    names = [n for n in subject.names if n != subject.neutral]
    out = {n: np.zeros(len(times)) for n in names}
    rig = bool(timeline.tracks.get("rig"))
    if rig:
        out.update({n: np.zeros(len(times)) for n in ARKIT_NAMES})
    for k, t in enumerate(times):
        state = timeline.sample(float(t))
        for n, v in state.rig_weights.items():
            out[n][k] = v
        w = state.weights
        total = sum(w.values())
        if not total:
            continue
        for n in names:
            out[n][k] = w.get(n, 0.0) / total
    return times, out
