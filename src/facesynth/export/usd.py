"""OpenUSD export of a Subject (``.usda``, ``.usdc``/``.usd`` or a packaged ``.usdz``): the
neutral as a mesh, every other expression as a blend shape, every expression's textures as a
variant, a skeleton for head pose and gaze, and optionally a timeline as a skeletal animation.

What USD readers (usdview, Blender's USD importer, Houdini, Omniverse, Apple's Quick Look for
``.usdz``) get, in the schemas of OpenUSD (Pixar, https://openusd.org):

* ``/Head``, a ``SkelRoot`` and the default prim, with stage metadata ``upAxis = "Y"`` and
  ``metersPerUnit = 1`` (coordinates in metres, as in the GLB; the face looks toward +z);
* ``/Head/Mesh``: the template's polygons as they are (quads stay quads, unlike glTF's
  triangles), its UVs as the face-varying primvar ``st`` (each material's UDIM tile shifted back
  to [0, 1]), vertex normals, and a ``GeomSubset`` per material bound to a ``UsdPreviewSurface``
  whose ``UsdUVTexture`` reads the material's PNG. ICT's transparent overlay shells and lash cards
  are left out (as in the GLB), and so are the vertices only they use: the primvar
  ``facesynth:templateVertex`` gives each point's template vertex id;
* a ``UsdSkelBlendShape`` per non-neutral expression, named after it (sparse offsets from the
  neutral, normal offsets too), so that weights ``w`` give the paper's blend (§4) ``N + sum_i
  w_i (E_i - N)``;
* the variant set ``expression`` on ``/Head`` with one variant per expression choosing its
  textures (the neutral's selected): USD's own form of the GLB's material variants;
* ``/Head/Skeleton`` with joints ``head`` (at the centre of the neutral's face) and
  ``head/eye_left``, ``head/eye_right`` (at the eyeballs' centres), every eyeball point bound to
  its eye and the rest to the head, as in the GLB; with a timeline,
  ``/Head/Skeleton/Animation`` holds the blend-shape weights and the joints' motion at the
  timeline's frames (``timeCodesPerSecond`` = its rate), each frame facesynth's own pose
  (:func:`facesynth.expression.posed_vertices`).

Textures sit beside a ``.usda``/``.usdc`` file in ``NAME_textures/`` (referenced by relative
paths) and inside a ``.usdz``. Needs ``usd-core`` (``pip install "facesynth[usd]"``).
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from facesynth.errors import InputError, MissingDependencyError
from facesynth.export.gltf import CM_TO_M, HeadMotion, SkinRest, _joint_tracks, animation_samples
from facesynth.expression import Subject
from facesynth.fileio import atomic_write_bytes
from facesynth.images import encode_image
from facesynth.render.mesh import OVERLAY_MATERIALS
from facesynth.template import Template, vertex_normals
from facesynth.typing import F64

__all__ = ["USD_SUFFIXES", "UsdSummary", "write_usd"]

USD_SUFFIXES = (".usda", ".usdc", ".usd", ".usdz")
# Offsets below this (metres) are left out of a blend shape's sparse points.
OFFSET_EPS_M = 1e-7


@dataclass(frozen=True)
class UsdSummary:
    """What was written: points and faces of the mesh, blend shapes and variants (expression
    names), frames of the animation, the file's size in bytes (a ``.usdz`` holds the textures;
    beside a ``.usda``/``.usdc`` they are ``texture_files``)."""

    path: str
    points: int
    faces: int
    blend_shapes: tuple[str, ...]
    variants: tuple[str, ...]
    animation_frames: int
    bytes: int
    texture_files: tuple[str, ...] = ()


def _pxr() -> Any:
    try:
        import pxr
        from pxr import Gf, Sdf, Usd, UsdGeom, UsdShade, UsdSkel, UsdUtils, Vt  # noqa: F401
    except ImportError:  # pragma: no cover - the test environment has usd-core
        raise MissingDependencyError(
            'USD export needs usd-core: pip install "facesynth[usd]" (or pip install usd-core)'
        ) from None
    return pxr


def _identifier(name: str) -> str:
    """A prim name for ``name``: letters, digits and underscores, not starting with a digit."""
    out = re.sub(r"[^A-Za-z0-9_]", "_", name)
    return out if out and not out[0].isdigit() else f"_{out}"


def write_usd(
    path: str | os.PathLike[str],
    subject: Subject,
    template: Template,
    *,
    weights_over_time: tuple[F64, Mapping[str, F64]] | None = None,
    motion: HeadMotion | None = None,
    fps: float = 30.0,
) -> UsdSummary:
    """Write ``subject`` as OpenUSD (atomically; see the module's docstring for what it holds).

    Args:
        path: ``.usda`` (text), ``.usdc``/``.usd`` (binary crate) or ``.usdz`` (a package
            with its textures).
        subject: expressions in the template's topology, with their textures.
        template: their topology, UVs and materials.
        weights_over_time: optional ``(times (F,) seconds, expression -> (F,) weights)`` as for
            :func:`facesynth.export.write_glb`, at time codes ``time * fps``.
        motion: optional head pose and gaze at the same times.
        fps: the stage's time codes per second (the timeline's frame rate).
    """
    pxr = _pxr()
    Gf, Sdf, Usd, UsdGeom, UsdShade, UsdSkel, Vt = (
        pxr.Gf, pxr.Sdf, pxr.Usd, pxr.UsdGeom, pxr.UsdShade, pxr.UsdSkel, pxr.Vt
    )  # fmt: skip
    out = Path(path)
    suffix = out.suffix.lower()
    if suffix not in USD_SUFFIXES:
        raise InputError(f"path: expected a {', '.join(USD_SUFFIXES)} file name, got {out.name!r}")
    if not (fps > 0 and np.isfinite(fps)):
        raise InputError(f"fps: expected a positive frame rate, got {fps}")
    neutral = subject.expressions[subject.neutral]
    if neutral.vertices.shape != template.vertices.shape:
        raise InputError(
            f"subject: expressions have {neutral.vertices.shape[0]} vertices, "
            f"the template {template.n_vertices}"
        )
    others = [n for n in subject.names if n != subject.neutral]

    # The polygons drawn (ICT's overlay shells and lash cards left out) and the points they use.
    dropped = [template.materials.index(m) for m in OVERLAY_MATERIALS if m in template.materials]
    faces = np.nonzero(~np.isin(template.face_material, dropped))[0]
    polys = template.faces[faces]
    counts = (polys >= 0).sum(axis=1).astype(np.int32)
    used = np.unique(polys[polys >= 0])
    new_id = np.full(template.n_vertices, -1, dtype=np.int64)
    new_id[used] = np.arange(len(used))
    corner = polys >= 0
    indices = new_id[polys[corner]].astype(np.int32)  # row-major: each face's corners in order
    uv_ids = template.face_uvs[faces][corner]
    material_of_face = template.face_material[faces]
    # Each material's UDIM tile back to [0, 1] (the textures are one image per material).
    tile = np.zeros(len(template.materials))
    for m in np.unique(material_of_face):
        ids = template.face_uvs[faces[material_of_face == m]]
        tile[m] = np.floor(template.uvs[ids[ids >= 0], 0].min() + 1e-6)
    corner_material = np.repeat(material_of_face, counts)
    st = template.uvs[uv_ids] - np.stack([tile[corner_material], np.zeros(len(uv_ids))], axis=1)

    tris = template.triangles.astype(np.int32)
    base_n = vertex_normals(neutral.vertices, tris)
    points = neutral.vertices[used] * CM_TO_M

    with tempfile.TemporaryDirectory(
        prefix=".facesynth-usd-", dir=out.parent if out.parent.exists() else None
    ) as tmp:
        work = Path(tmp)
        layer_suffix = ".usdc" if suffix == ".usdz" else suffix
        layer_path = work / f"{out.stem}{layer_suffix}"
        textures_dir = f"{out.stem}_textures"
        (work / textures_dir).mkdir()
        stage = Usd.Stage.CreateNew(str(layer_path))
        UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
        UsdGeom.SetStageMetersPerUnit(stage, 1.0)
        root = UsdSkel.Root.Define(stage, "/Head")
        stage.SetDefaultPrim(root.GetPrim())
        root.GetPrim().SetMetadata("comment", f"{subject.name}: written by facesynth")

        mesh = UsdGeom.Mesh.Define(stage, "/Head/Mesh")
        mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points.astype(np.float32)))
        mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(counts))
        mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(indices))
        mesh.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(base_n[used].astype(np.float32)))
        mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
        lo, hi = points.min(axis=0), points.max(axis=0)
        mesh.CreateExtentAttr(Vt.Vec3fArray([Gf.Vec3f(*map(float, lo)), Gf.Vec3f(*map(float, hi))]))
        primvars = UsdGeom.PrimvarsAPI(mesh.GetPrim())
        primvars.CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.faceVarying).Set(
            Vt.Vec2fArray.FromNumpy(st.astype(np.float32))
        )
        primvars.CreatePrimvar(
            "facesynth:templateVertex", Sdf.ValueTypeNames.IntArray, UsdGeom.Tokens.vertex
        ).Set(Vt.IntArray.FromNumpy(used.astype(np.int32)))

        # Skeleton: head and eyes, as in the GLB.
        rest = SkinRest.of(neutral.vertices, template)
        eye_names = list(rest.eye_names)
        joints = ["head", *(f"head/{n}" for n in eye_names)]

        def translate(v_m: F64) -> Any:
            return Gf.Matrix4d(1.0).SetTranslate(Gf.Vec3d(*map(float, v_m)))

        skel = UsdSkel.Skeleton.Define(stage, "/Head/Skeleton")
        skel.CreateJointsAttr(joints)
        bind = [rest.head, *rest.eyes]
        skel.CreateBindTransformsAttr(Vt.Matrix4dArray([translate(c * CM_TO_M) for c in bind]))
        skel.CreateRestTransformsAttr(Vt.Matrix4dArray([translate(t) for t in rest.local_translations_m()]))
        joint_of = np.zeros(template.n_vertices, dtype=np.int32)
        for k, n in enumerate(eye_names):
            joint_of[np.asarray(template.rigid_groups[n])] = k + 1
        binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
        binding.CreateSkeletonRel().SetTargets([skel.GetPath()])
        binding.CreateJointIndicesPrimvar(False, 1).Set(Vt.IntArray.FromNumpy(joint_of[used]))
        binding.CreateJointWeightsPrimvar(False, 1).Set(
            Vt.FloatArray.FromNumpy(np.ones(len(used), np.float32))
        )
        binding.CreateGeomBindTransformAttr(Gf.Matrix4d(1.0))

        # Blend shapes: sparse offsets from the neutral.
        shape_paths = []
        for name in others:
            ex = subject.expressions[name].vertices
            offsets = (ex - neutral.vertices)[used] * CM_TO_M
            normal_offsets = (vertex_normals(ex, tris) - base_n)[used]
            moved = np.nonzero(
                (np.abs(offsets).max(axis=1) > OFFSET_EPS_M) | (np.abs(normal_offsets).max(axis=1) > 1e-6)
            )[0]
            shape = UsdSkel.BlendShape.Define(stage, mesh.GetPath().AppendChild(_identifier(name)))
            shape.CreateOffsetsAttr(Vt.Vec3fArray.FromNumpy(offsets[moved].astype(np.float32)))
            shape.CreateNormalOffsetsAttr(Vt.Vec3fArray.FromNumpy(normal_offsets[moved].astype(np.float32)))
            shape.CreatePointIndicesAttr(Vt.IntArray.FromNumpy(moved.astype(np.int32)))
            shape_paths.append(shape.GetPath())
        if others:
            binding.CreateBlendShapesAttr(others)
            binding.CreateBlendShapeTargetsRel().SetTargets(shape_paths)

        # Materials, one per material drawn, their texture file chosen by the expression variant.
        UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim())
        shaders: dict[str, Any] = {}
        for m in np.unique(material_of_face):
            name = template.materials[m]
            ident = _identifier(name)
            material = UsdShade.Material.Define(stage, f"/Head/Materials/{ident}")
            surface = UsdShade.Shader.Define(stage, f"/Head/Materials/{ident}/Surface")
            surface.CreateIdAttr("UsdPreviewSurface")
            surface.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(0.8)
            surface.CreateInput("metallic", Sdf.ValueTypeNames.Float).Set(0.0)
            reader = UsdShade.Shader.Define(stage, f"/Head/Materials/{ident}/UV")
            reader.CreateIdAttr("UsdPrimvarReader_float2")
            reader.CreateInput("varname", Sdf.ValueTypeNames.Token).Set("st")
            texture = UsdShade.Shader.Define(stage, f"/Head/Materials/{ident}/Texture")
            texture.CreateIdAttr("UsdUVTexture")
            texture.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(
                reader.ConnectableAPI(), "result"
            )
            for wrap in ("wrapS", "wrapT"):
                texture.CreateInput(wrap, Sdf.ValueTypeNames.Token).Set("clamp")
            texture.CreateInput("sourceColorSpace", Sdf.ValueTypeNames.Token).Set("sRGB")
            texture.CreateInput("file", Sdf.ValueTypeNames.Asset)
            rgb = texture.CreateOutput("rgb", Sdf.ValueTypeNames.Float3)
            surface.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(rgb)
            material.CreateSurfaceOutput().ConnectToSource(surface.ConnectableAPI(), "surface")
            subset = UsdGeom.Subset.CreateGeomSubset(
                mesh, ident, UsdGeom.Tokens.face, Vt.IntArray.FromNumpy(
                    np.nonzero(material_of_face == m)[0].astype(np.int32)
                ), "materialBind", UsdGeom.Tokens.nonOverlapping,
            )  # fmt: skip
            UsdShade.MaterialBindingAPI.Apply(subset.GetPrim()).Bind(material)
            shaders[name] = texture

        # The textures, one file per distinct picture, chosen per expression in its variant
        # (only there: a local opinion would be stronger than every variant's).
        written: dict[bytes, str] = {}
        variants = [n for n in subject.names if subject.expressions[n].textures]
        vset = root.GetPrim().GetVariantSets().AddVariantSet("expression")
        for expr in variants:
            own = subject.expressions[expr].textures
            fallback = neutral.textures
            vset.AddVariant(expr)
            vset.SetVariantSelection(expr)
            with vset.GetVariantEditContext():
                for name, texture in shaders.items():
                    picture = own.get(name, own.get("", fallback.get(name, fallback.get(""))))
                    if picture is None:
                        continue
                    png = encode_image(picture)
                    digest = hashlib.sha1(png).digest()
                    if digest not in written:
                        rel = f"{textures_dir}/{_identifier(expr)}_{_identifier(name)}.png"
                        (work / rel).write_bytes(png)
                        written[digest] = rel
                    texture.GetInput("file").Set(Sdf.AssetPath(f"./{written[digest]}"))
        if variants:
            vset.SetVariantSelection(subject.neutral if subject.neutral in variants else variants[0])

        frames = _animate(
            stage, skel, joints, others, weights_over_time, motion, fps, subject, template, rest, pxr
        )
        stage.GetRootLayer().Save()
        del stage
        if suffix == ".usdz":
            package = work / f"{out.stem}.usdz"
            if not pxr.UsdUtils.CreateNewUsdzPackage(Sdf.AssetPath(str(layer_path)), str(package)):
                raise InputError(f"path: could not package {out.name}")  # pragma: no cover
            atomic_write_bytes(out, package.read_bytes())
            size = out.stat().st_size
            texture_files: tuple[str, ...] = ()
        else:
            # Textures first, then the layer that names them: it never names a missing file.
            dest = out.parent / textures_dir
            dest.mkdir(parents=True, exist_ok=True)
            for rel in written.values():
                shutil.copyfile(work / rel, out.parent / rel)
            os.replace(layer_path, out)
            size = out.stat().st_size
            texture_files = tuple(str(out.parent / rel) for rel in written.values())
    return UsdSummary(
        str(out), len(used), len(faces), tuple(others), tuple(variants), frames, size, texture_files
    )


def _animate(
    stage: Any,
    skel: Any,
    joints: list[str],
    others: list[str],
    weights_over_time: tuple[F64, Mapping[str, F64]] | None,
    motion: HeadMotion | None,
    fps: float,
    subject: Subject,
    template: Template,
    rest: SkinRest,
    pxr: Any,
) -> int:
    """The SkelAnimation of the blend-shape weights and the joints; the frame count (0: none).

    Without a timeline it holds the rest pose and weights 0 as plain values (no time samples):
    the weights a tool sets to show a blend shape."""
    Gf, UsdSkel, Vt = pxr.Gf, pxr.UsdSkel, pxr.Vt
    local = rest.local_translations_m()
    samples = animation_samples(subject, weights_over_time, motion)
    if samples is None:
        anim = UsdSkel.Animation.Define(stage, skel.GetPath().AppendChild("Animation"))
        anim.CreateJointsAttr(joints)
        anim.CreateBlendShapesAttr(others)
        anim.CreateTranslationsAttr().Set(Vt.Vec3fArray.FromNumpy(local.astype(np.float32)))
        anim.CreateRotationsAttr().Set(Vt.QuatfArray([Gf.Quatf(1.0, 0.0, 0.0, 0.0)] * len(joints)))
        anim.CreateScalesAttr().Set(Vt.Vec3hArray([Gf.Vec3h(1.0, 1.0, 1.0)] * len(joints)))
        anim.CreateBlendShapeWeightsAttr().Set(Vt.FloatArray.FromNumpy(np.zeros(len(others), np.float32)))
        UsdSkel.BindingAPI.Apply(skel.GetPrim()).CreateAnimationSourceRel().SetTargets([anim.GetPath()])
        return 0
    times, W = samples
    eye_names = list(rest.eye_names)
    n_joints = len(joints)
    translations = np.repeat(local[None], len(times), axis=0)
    rotations = np.zeros((len(times), n_joints, 4))
    rotations[:, :, 3] = 1.0  # x, y, z, w: identity
    if motion is not None:
        neutral = subject.expressions[subject.neutral].vertices
        tracks = _joint_tracks(
            motion, W, [subject.expressions[n].vertices for n in others], neutral, template, eye_names
        )
        for target, joint, values in tracks:
            j = 0 if joint == "head" else 1 + eye_names.index(joint)
            if target == "translation":
                translations[:, j] = values
            else:
                rotations[:, j] = values
    anim = UsdSkel.Animation.Define(stage, skel.GetPath().AppendChild("Animation"))
    anim.CreateJointsAttr(joints)
    anim.CreateBlendShapesAttr(others)
    t_attr, r_attr, s_attr = (
        anim.CreateTranslationsAttr(),
        anim.CreateRotationsAttr(),
        anim.CreateScalesAttr(),
    )
    w_attr = anim.CreateBlendShapeWeightsAttr()
    s_attr.Set(Vt.Vec3hArray([Gf.Vec3h(1.0, 1.0, 1.0)] * n_joints))
    codes = times * fps  # USD time codes may be fractional: the samples keep their times
    for k, code in enumerate(codes):
        t_attr.Set(Vt.Vec3fArray.FromNumpy(translations[k].astype(np.float32)), float(code))
        quats = [Gf.Quatf(float(q[3]), float(q[0]), float(q[1]), float(q[2])) for q in rotations[k]]
        r_attr.Set(Vt.QuatfArray(quats), float(code))
        w_attr.Set(Vt.FloatArray.FromNumpy(W[k].astype(np.float32)), float(code))
    UsdSkel.BindingAPI.Apply(skel.GetPrim()).CreateAnimationSourceRel().SetTargets([anim.GetPath()])
    stage.SetTimeCodesPerSecond(fps)
    stage.SetFramesPerSecond(fps)
    stage.SetStartTimeCode(float(codes[0]))
    stage.SetEndTimeCode(float(codes[-1]))
    return len(times)
