import numpy as np

from facesynth.render import TexturedMesh
from facesynth.synth import make_scene
from facesynth.template import load_ict_shape
from facesynth.texture import Photo, extract_atlas
from facesynth.texture.parts import frontal_photo, opening_brightness, part_photos


def flat_photos(scene, colours):
    return [
        Photo(
            name,
            cam,
            np.broadcast_to(np.array(colours[k], dtype=np.float32), (cam.height, cam.width, 3)).copy(),
        )
        for k, (name, cam) in enumerate(scene.truth.cameras.items())
    ]


def test_eyes_and_teeth_from_the_frontal_photo_ears_from_the_side(template) -> None:
    scene = make_scene(2, n_cameras=5, sigma_px=0.0, identity_sigma=0.0)
    photos = flat_photos(scene, [(1, 0, 0), (0.5, 0.5, 0), (0, 0, 1), (0, 0.5, 0.5), (0, 1, 0)])
    centre = template.vertices[template.region("face")].mean(axis=0)
    front = frontal_photo(photos, centre)
    masks = part_photos(template, template.vertices, photos)
    eye_tris = np.isin(template.triangles, template.rigid_groups["eye_left"]).all(axis=1)
    assert np.all(masks[eye_tris] == 1 << front)
    az = {p.name: np.degrees(np.arctan2(*(p.camera.centre - centre)[[0, 2]])) for p in photos}
    left_ear = (template.triangles.max(axis=1) < template.regions["face"][1]) & np.all(
        template.vertices[template.triangles, 0] > 8.0, axis=1
    )
    allowed = {photos[k].name for k in range(5) if masks[left_ear][0] >> k & 1}
    assert allowed == {n for n, a in az.items() if a >= 30}
    # ICT's eyes share UV space with the face (each material has its own texture), so check the
    # texturing on the teeth alone, whose UV tile (u in [3, 4]) is theirs: shifted to [0, 1].
    teeth = np.isin(template.triangles, template.rigid_groups["teeth_upper"]).all(axis=1)
    tri = template.triangles[teeth].astype(np.int64)
    tri_uv = template.triangle_uvs[teeth].astype(np.int64)
    uvs = template.uvs - np.array([3.0, 0.0])
    mesh = TexturedMesh(template.vertices, tri, uvs, tri_uv)
    atlas = extract_atlas(mesh, photos, size=256, colour_consistency=False, triangle_photos=masks[teeth])
    assert atlas.seen.sum() > 500
    np.testing.assert_allclose(
        atlas.texture[atlas.seen],
        np.broadcast_to(photos[front].image[0, 0], (atlas.seen.sum(), 3)),
        atol=1e-4,
    )
    everyone = extract_atlas(mesh, photos, size=256, colour_consistency=False)
    assert np.abs(everyone.texture[everyone.seen] - photos[front].image[0, 0]).max() > 0.1  # others mix in


def test_eye_and_teeth_brightness_follow_the_openings(template) -> None:
    open_ = opening_brightness(template, template.vertices)
    blink = template.vertices + (load_ict_shape("eyeBlink_L") - template.vertices)
    closed = opening_brightness(template, blink)
    eye = template.rigid_groups["eye_left"]
    assert closed[eye].max() < open_[eye].min()
    other = np.setdiff1d(np.arange(template.n_vertices), np.concatenate(list(template.rigid_groups.values())))
    assert np.all(open_[other] == 1.0)
    jaw = template.vertices + (load_ict_shape("jawOpen") - template.vertices)
    teeth = template.rigid_groups["teeth_upper"]
    assert opening_brightness(template, jaw)[teeth].min() > open_[teeth].max()


def test_view_dependent_rendering_honours_part_photos(template) -> None:
    from facesynth.render import rasterize
    from facesynth.texture import ViewDependentRenderer

    scene = make_scene(2, n_cameras=5, sigma_px=0.0, identity_sigma=0.0)
    photos = flat_photos(scene, [(1, 0, 0), (0.5, 0.5, 0), (0, 0, 1), (0, 0.5, 0.5), (0, 1, 0)])
    mesh = TexturedMesh.from_template(template)
    centre = template.vertices[template.region("face")].mean(axis=0)
    front = frontal_photo(photos, centre)
    masks = part_photos(template, template.vertices, photos, triangles=mesh.triangles)
    renderer = ViewDependentRenderer(mesh, photos, triangle_photos=masks)
    cam = photos[1].camera  # a side view: left alone it would blend its own colour into the eyes
    image, _ = renderer.render(cam, supersample=1)
    frag = rasterize(cam, mesh.vertices, mesh.triangles)
    eye_tris = np.isin(mesh.triangles, template.rigid_groups["eye_right"]).all(axis=1)
    eye = frag.mask & eye_tris[np.maximum(frag.triangle, 0)]
    seen = eye & (image.sum(axis=2) > 0)
    assert seen.sum() > 10
    np.testing.assert_allclose(np.median(image[seen], axis=0), photos[front].image[0, 0], atol=1e-3)


def test_view_dependent_rendering_has_no_holes_with_a_per_material_fallback(template) -> None:
    """Where no chosen (or allowed) photograph sees a pixel (inside the mouth, under the
    eyelids, the back of the head from a new view), the view-independent textures fill it."""
    from facesynth.render import rasterize
    from facesynth.rotation import view_direction, view_rotation
    from facesynth.texture import ViewDependentRenderer
    from facesynth.texture.materials import template_textures

    scene = make_scene(2, n_cameras=5, sigma_px=0.0, identity_sigma=0.0)
    photos = flat_photos(scene, [(1, 0, 0), (0.5, 0.5, 0), (0, 0, 1), (0, 0.5, 0.5), (0, 1, 0)])
    mesh, atlases = template_textures(template, template.vertices, photos, 128)
    fallback = {name: a.texture for name, a in atlases.items()}
    masks = part_photos(template, template.vertices, photos, triangles=mesh.triangles)
    renderer = ViewDependentRenderer(mesh, photos, triangle_photos=masks)
    R = view_rotation(120.0, 10.0)  # from behind the left ear: most of it no photograph sees
    from facesynth.camera import Camera

    cam = Camera.centred(R, -R @ (60.0 * view_direction(120.0, 10.0)), 900.0, 160, 160)
    covered = rasterize(cam, mesh.vertices, mesh.triangles).mask
    holes, _ = renderer.render(cam, supersample=2)
    filled, _ = renderer.render(cam, supersample=2, fallback_texture=fallback)
    black = filled.sum(axis=2) < 1e-6
    assert (holes.sum(axis=2) < 1e-6)[covered].mean() > 0.05  # without a fallback: holes
    assert black[covered].mean() < 0.01
