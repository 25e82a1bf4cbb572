"""``facesynth texture`` and ``facesynth render``: the photographs onto a mesh (§3) and back."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from tqdm import tqdm

from facesynth.annotations import load_annotations
from facesynth.camera import Camera
from facesynth.camera_file import load_cameras
from facesynth.cli.common import Subcommands
from facesynth.errors import InputError

if TYPE_CHECKING:
    from numpy.typing import NDArray

    from facesynth.images import Photo
    from facesynth.render import TexturedMesh

__all__ = ["register_render", "register_texture"]


def _load_photos(annotations_path: str, cameras_path: str) -> list[Photo]:
    from facesynth.texture.photos import load_photos

    return load_photos(
        load_annotations(annotations_path),
        load_cameras(cameras_path),
        where=annotations_path,
        cameras_where=cameras_path,
    )


def _part_photos_if_template(mesh: TexturedMesh, photos: list[Photo]) -> NDArray[np.int64] | None:
    """§3.4 photo assignments (eyes and teeth frontal, ears from the side) for a mesh in the
    template's topology; None for any other mesh."""
    from facesynth.template import load_template
    from facesynth.texture.parts import part_photos

    template = load_template()
    if len(mesh.vertices) != template.n_vertices:
        return None
    return part_photos(template, mesh.vertices, photos, triangles=mesh.triangles)


def _cmd_texture(args: argparse.Namespace) -> int:
    from facesynth.images import save_image
    from facesynth.render import TexturedMesh
    from facesynth.texture import extract_atlas

    photos = _load_photos(args.annotations, args.cameras)
    mesh = TexturedMesh.from_obj(args.mesh, scale=_mesh_scale(args))
    start = time.perf_counter()
    consistency = not args.no_colour_consistency
    note = ""
    if not args.no_register and args.kind == "atlas":
        from facesynth.texture.registration import register_photos

        reg = register_photos(mesh, photos)
        photos = reg.photos
        note = f"; photographs registered (median shift {np.median(list(reg.shift_px.values())):.1f} px)"
    bar = tqdm(
        total=2 + 2 * len(photos),
        desc="texture",
        unit="step",
        file=sys.stderr,
        leave=False,
        disable=not sys.stderr.isatty(),  # no bar through a pipe (a log)
    )

    def progress(label: str) -> None:
        bar.set_postfix_str(label)
        bar.update()

    if args.kind == "cylindrical":
        from facesynth.meshio import write_triangle_obj
        from facesynth.texture.cylinder import extract_cylindrical

        atlas, cyl_mesh = extract_cylindrical(
            mesh, photos, size=args.texture_size, colour_consistency=consistency
        )
        obj = Path(args.output).with_suffix(".obj")
        write_triangle_obj(
            obj,
            cyl_mesh.vertices,
            cyl_mesh.uvs,
            cyl_mesh.triangles,
            cyl_mesh.triangle_uvs,
            texture_file=Path(args.output).name,
        )
        note += f"; the mesh with cylindrical UVs is {obj}"
    elif len(mesh.texture_groups()) > 1:
        from facesynth.meshio import material_library, write_mtl
        from facesynth.texture.materials import extract_material_textures

        textures = extract_material_textures(
            mesh,
            photos,
            size=args.texture_size,
            colour_consistency=consistency,
            progress=progress,
            triangle_photos=_part_photos_if_template(mesh, photos),
            blend=args.blend,
        )
        out = Path(args.output)
        # The same MTL as the build's: the untextured materials (ICT's overlay shells) transparent.
        entries = material_library(out.stem, list(textures), mesh.materials)
        for name, tex_m in list(textures.items())[1:]:  # the first is the output itself, below
            save_image(out.with_name(str(entries[name])), tex_m.texture)
        write_mtl(out.with_suffix(".mtl"), entries)
        atlas = next(iter(textures.values()))
        note += (
            f"; one texture per material ({len(textures)}): {out.name} and {out.stem}_<material>.png, "
            f"listed in {out.with_suffix('.mtl').name}"
        )
    else:
        atlas = extract_atlas(
            mesh,
            photos,
            size=args.texture_size,
            colour_consistency=consistency,
            progress=progress,
            blend=args.blend,
        )
    bar.close()
    elapsed = time.perf_counter() - start
    save_image(args.output, atlas.texture)
    seen_path = Path(args.output).with_name(Path(args.output).stem + "_seen.png")
    save_image(seen_path, atlas.seen.astype(np.float64))
    print(
        f"wrote {args.output} ({args.texture_size}x{args.texture_size} from {len(photos)} photographs, "
        f"{elapsed:.1f} s); "
        f"{100 * atlas.unseen_fraction:.1f} % of the UV area unseen and filled, mask in {seen_path}{note}"
    )
    return 0


def _mesh_scale(args: argparse.Namespace) -> float:
    """Centimetres per unit of ``--mesh`` (its ``--units``, else the unit its facesynth comment
    says, else centimetres), times ``--mesh-scale``."""
    from facesynth.meshio import obj_unit_cm

    unit = (100.0 if args.units == "m" else 1.0) if args.units != "auto" else obj_unit_cm(args.mesh) or 1.0
    return unit * float(args.mesh_scale)


def _add_mesh_units(parser: argparse.ArgumentParser) -> None:
    """``--units`` and ``--mesh-scale`` of ``--mesh`` (:func:`_mesh_scale` reads them)."""
    parser.add_argument(
        "--mesh-scale",
        type=float,
        default=1.0,
        help="multiply the mesh's coordinates further (e.g. 100 for an OBJ in metres that does not say so)",
    )
    parser.add_argument(
        "--units",
        choices=["auto", "cm", "m"],
        default="auto",
        help="units of --mesh (default auto: what its '# units:' comment says, as facesynth's exports "
        "write it, else cm, facesynth's own)",
    )


def _render_camera(args: argparse.Namespace) -> Camera:
    from facesynth.rotation import view_direction, view_rotation

    if args.view is not None:
        # The camera to render from comes from --view-cameras (e.g. `facesynth locate`'s file)
        # when given, else from the photographs' --cameras: the two need not be merged by hand.
        source = args.view_cameras or args.cameras
        if not source:
            raise InputError("--view needs --cameras or --view-cameras")
        cameras = load_cameras(source).cameras
        if args.view not in cameras:
            flag = "--view-cameras" if args.view_cameras else "--cameras"
            raise InputError(f"--view: no camera {args.view!r} in {flag} {source} (has {sorted(cameras)})")
        return cameras[args.view]
    if args.azimuth is None:
        raise InputError("give --view NAME or a free viewpoint with --azimuth (and --elevation, --focal)")
    R = view_rotation(args.azimuth, args.elevation)
    centre = np.asarray(args.target, dtype=np.float64) + args.distance * view_direction(
        args.azimuth, args.elevation
    )
    return Camera.centred(R, -R @ centre, args.focal, args.size, args.size)


def _cmd_render(args: argparse.Namespace) -> int:
    from facesynth.images import load_image, save_image
    from facesynth.render import TexturedMesh, render_textured
    from facesynth.texture.view_dependent import ViewDependentRenderer

    mesh = TexturedMesh.from_obj(args.mesh, scale=_mesh_scale(args))
    camera = _render_camera(args)
    texture: object = load_image(args.texture) if args.texture else None
    groups = mesh.texture_groups()
    if args.texture and len(groups) > 1:
        from facesynth.meshio import texture_file_names

        # One texture per material, named as `facesynth texture` and `facesynth build` write them.
        base = Path(args.texture)
        per_material = {}
        files = texture_file_names(base.stem, [name for name, _, _ in groups])
        for name, _, _ in groups:
            file = base.with_name(files[name])
            if not file.is_file():
                raise InputError(f"--texture: the mesh has several materials; {file.name} is missing")
            per_material[name] = load_image(file)
        texture = per_material
    start = time.perf_counter()
    if args.view_dependent:
        if not (args.annotations and args.cameras):
            raise InputError("--view-dependent needs --annotations (the photographs) and --cameras")
        photos = _load_photos(args.annotations, args.cameras)
        renderer = ViewDependentRenderer(
            mesh,
            photos,
            neighbours=args.neighbours,
            triangle_photos=_part_photos_if_template(mesh, photos),
        )
        # Where no photograph sees a pixel, the view-independent texture (one, or one per material).
        image, _ = renderer.render(camera, fallback_texture=texture)  # type: ignore[arg-type]
    else:
        if texture is None:
            raise InputError("--texture is needed unless --view-dependent")
        image, _ = render_textured(camera, mesh, texture)  # type: ignore[arg-type]
    save_image(args.output, image)
    print(
        f"wrote {args.output} ({camera.width}x{camera.height}, {(time.perf_counter() - start) * 1e3:.0f} ms)"
    )
    return 0


def register_texture(sub: Subcommands) -> None:
    tex = sub.add_parser("texture", help="extract a texture from the photographs (§3.2, UV atlas)")
    tex.add_argument(
        "--annotations", required=True, help="annotations file listing the photographs (points optional)"
    )
    tex.add_argument("--cameras", required=True, help="cameras@1 file with a camera per photograph")
    tex.add_argument("--mesh", required=True, help="OBJ with texture coordinates (a fitted head or any mesh)")
    tex.add_argument("-o", "--output", required=True, help="texture PNG to write")
    tex.add_argument(
        "--kind",
        choices=["atlas", "cylindrical"],
        default="atlas",
        help="atlas: the mesh's own UVs (default); cylindrical: the paper's map (also writes an OBJ "
        "with its UVs)",
    )
    tex.add_argument(
        "--texture-size", type=int, default=1024, help="texture side in texels (default 1024, as the build's)"
    )
    _add_mesh_units(tex)
    tex.add_argument(
        "--no-colour-consistency", action="store_true", help="blend photographs without gain/offset matching"
    )
    tex.add_argument(
        "--blend",
        choices=["multiband", "select", "paper"],  # texture.BLENDS (imported lazily)
        default="multiband",
        help="multiband: low frequencies blended with the paper's weights, detail from the best-placed "
        "photographs (default); select: each patch of the surface from its best photograph alone, "
        "cross-faded at the borders (sharpest from many photographs); paper: the paper's weighted "
        "average (§3.2)",
    )
    tex.add_argument(
        "--no-register",
        action="store_true",
        help="blend the photographs as their cameras place them (default: first register them to each "
        "other on the mesh; atlas textures only)",
    )
    tex.set_defaults(func=_cmd_texture)


def register_render(sub: Subcommands) -> None:
    ren = sub.add_parser("render", help="render a textured mesh from a camera or a free viewpoint")
    ren.add_argument("--mesh", required=True, help="OBJ with texture coordinates")
    ren.add_argument("--texture", help="texture image (needed unless --view-dependent)")
    ren.add_argument(
        "--cameras", help="cameras@1 file of the photographs (for --view-dependent) and of --view"
    )
    ren.add_argument(
        "--view",
        help="name of the camera to render from, in --view-cameras if given, else in --cameras (it need "
        "not have a photograph)",
    )
    ren.add_argument(
        "--view-cameras",
        help="cameras@1 file holding the --view camera, e.g. from `facesynth locate` (default: --cameras); "
        "with --view-dependent, --cameras stays the photographs' cameras",
    )
    ren.add_argument("--azimuth", type=float, help="free viewpoint: azimuth in degrees")
    ren.add_argument(
        "--elevation", type=float, default=0.0, help="free viewpoint: elevation in degrees (default 0)"
    )
    ren.add_argument(
        "--focal", type=float, default=2000.0, help="free viewpoint: focal length in pixels (default 2000)"
    )
    ren.add_argument(
        "--distance", type=float, default=70.0, help="free viewpoint: distance in centimetres (default 70)"
    )
    ren.add_argument(
        "--target", type=float, nargs=3, default=(0.0, 0.0, 0.0), help="free viewpoint: point looked at"
    )
    ren.add_argument(
        "--size", type=int, default=1024, help="free viewpoint: image side, pixels (default 1024)"
    )
    ren.add_argument("--view-dependent", action="store_true", help="blend the nearest photographs (§3.3)")
    ren.add_argument("--annotations", help="annotations listing the photographs (with --view-dependent)")
    ren.add_argument("--neighbours", type=int, default=2, help="photographs blended per view (2 = the paper)")
    _add_mesh_units(ren)
    ren.add_argument("-o", "--output", required=True, help="image to write")
    ren.set_defaults(func=_cmd_render)
