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

Coordinates: the template's centimetres are scaled to metres (glTF's unit); +y up and the face
looking toward +z are glTF's conventions already. Texture coordinates: glTF's v runs down, so
``v_gltf = 1 - v``; ICT's UDIM tiles are shifted back to [0, 1] per material.
"""

from __future__ import annotations

import hashlib
import io
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from PIL import Image

from facesynth.errors import InputError
from facesynth.expression import Subject
from facesynth.fileio import atomic_write_bytes
from facesynth.render import TexturedMesh
from facesynth.template import Template, vertex_normals
from facesynth.typing import F64

__all__ = ["CM_TO_M", "GlbSummary", "timeline_weights", "write_glb"]

CM_TO_M = 0.01
VARIANTS = "KHR_materials_variants"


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


def _png(image: NDArray[np.floating]) -> bytes:
    u8 = np.clip(np.round(np.asarray(image, dtype=np.float64) * 255.0), 0, 255).astype(np.uint8)
    buf = io.BytesIO()
    Image.fromarray(u8).save(buf, format="PNG")
    return buf.getvalue()


def write_glb(
    path: str | os.PathLike[str],
    subject: Subject,
    template: Template,
    *,
    weights_over_time: tuple[F64, Mapping[str, F64]] | None = None,
    variants: bool = True,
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
        variants: each expression's textures as a material variant (``KHR_materials_variants``,
            variant names = expression names, the neutral's the default materials); off: the
            neutral's textures only.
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
        ctype = {np.dtype(np.float32): g.FLOAT, np.dtype(np.uint32): g.UNSIGNED_INT}[a.dtype]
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
    for name in others:
        ex = subject.expressions[name]
        d_pos = ((ex.vertices - neutral.vertices)[split_v] * CM_TO_M).astype(np.float32)
        n_ex = vertex_normals(ex.vertices, template.triangles.astype(np.int32))
        d_nrm = (n_ex - base_n)[split_v].astype(np.float32)
        target_accs.append(
            {"POSITION": accessor(d_pos, g.VEC3, bounds=True), "NORMAL": accessor(d_nrm, g.VEC3)}
        )

    images, textures, materials, primitives = [], [], [], []
    texture_of: dict[bytes, int] = {}  # a picture's PNG digest -> its texture index
    material_of: dict[tuple[str, bytes | None], int] = {}  # (material, digest) -> its index

    png_of: dict[int, bytes] = {}  # id(picture) -> its PNG (one picture may serve materials)

    def material_for(name: str, label: str, picture: NDArray[np.floating] | None) -> int:
        png = None
        if picture is not None:
            if id(picture) not in png_of:
                png_of[id(picture)] = _png(picture)
            png = png_of[id(picture)]
        digest = hashlib.sha1(png).digest() if png is not None else None
        if (name, digest) in material_of:  # the same picture on the same material: one material
            return material_of[name, digest]
        material = g.Material(name=label, doubleSided=False)
        material.pbrMetallicRoughness = g.PbrMetallicRoughness(metallicFactor=0.0, roughnessFactor=0.8)
        if png is not None and digest is not None:
            if digest not in texture_of:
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
            attributes=g.Attributes(POSITION=pos_acc, NORMAL=nrm_acc, TEXCOORD_0=uv_acc),
            indices=idx_acc,
            material=default,
            targets=[g.Attributes(**t) for t in target_accs] if target_accs else None,
        )
        if mappings:
            primitive.extensions = {
                VARIANTS: {"mappings": [{"material": m, "variants": vs} for m, vs in mappings.items()]}
            }
        primitives.append(primitive)
    gmesh = g.Mesh(name=subject.name, primitives=primitives, weights=[0.0] * len(others) if others else None)
    if others:
        gmesh.extras = {"targetNames": others}
    animations = []
    frames = 0
    if weights_over_time is not None:
        times, w = weights_over_time
        t = np.asarray(times, dtype=np.float32)
        if t.ndim != 1 or len(t) < 2 or np.any(np.diff(t) <= 0):
            raise InputError("weights_over_time: times must be 2 or more increasing seconds")
        unknown = set(w) - set(subject.names)
        if unknown:
            raise InputError(f"weights_over_time: unknown expression(s) {sorted(unknown)}")
        if not others:
            raise InputError(
                "weights_over_time: the subject has no expression besides the neutral to animate"
            )
        matrix = np.zeros((len(t), len(others)), dtype=np.float32)
        for j, name in enumerate(others):
            if name in w:
                col = np.asarray(w[name], dtype=np.float32)
                if col.shape != t.shape:
                    raise InputError(f"weights_over_time[{name!r}]: expected {len(t)} weights")
                matrix[:, j] = col
        t_acc = accessor(t, g.SCALAR, target=None, bounds=True)
        w_acc = accessor(matrix.reshape(-1), g.SCALAR, target=None)
        sampler = g.AnimationSampler(input=t_acc, output=w_acc, interpolation="LINEAR")
        channel = g.AnimationChannel(sampler=0, target=g.AnimationChannelTarget(node=0, path="weights"))
        animations.append(g.Animation(name="timeline", samplers=[sampler], channels=[channel]))
        frames = len(t)
    blob = b"".join(blobs)
    blob += b"\0" * ((-len(blob)) % 4)
    gltf = g.GLTF2(
        asset=g.Asset(version="2.0", generator="facesynth"),
        scene=0,
        scenes=[g.Scene(nodes=[0])],
        nodes=[g.Node(mesh=0, name=subject.name)],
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
        str(path), len(split_v), len(primitives), tuple(others), frames, size, tuple(variant_names)
    )


def timeline_weights(
    timeline: object, subject: Subject, fps: float | None = None
) -> tuple[F64, dict[str, F64]]:
    """Sample a :class:`facesynth.animation.Timeline`'s blend track as morph weights over time.

    Each frame's blend weights are normalised to sum to 1 (the paper's blends are affine); the
    neutral's share is implied by the others'.
    """
    from facesynth.animation.timeline import Timeline

    if not isinstance(timeline, Timeline):
        raise InputError("timeline: expected a facesynth Timeline")
    times = timeline.frame_times(fps)
    names = [n for n in subject.names if n != subject.neutral]
    out = {n: np.zeros(len(times)) for n in names}
    for k, t in enumerate(times):
        w = timeline.sample(float(t)).weights
        total = sum(w.values())
        if not total:
            continue
        for n in names:
            out[n][k] = w.get(n, 0.0) / total
    return times, out
