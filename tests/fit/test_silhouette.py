"""Head silhouettes in the fit: a synthetic head whose skull the landmarks cannot see."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from facesynth.annotations import Annotations
from facesynth.camera_file import CameraSet
from facesynth.errors import InputError
from facesynth.fit import (
    FitResult,
    SilhouetteOptions,
    fit_annotations,
    refine_with_silhouettes,
    silhouette_iou,
    silhouette_marks,
)
from facesynth.fit.silhouette import head_triangles, silhouette_vertices
from facesynth.render import rasterize
from facesynth.synth import make_scene
from facesynth.template import Template

PRIOR = ("identity",)
SMOOTHING = 0.01
# How much farther out the true skull is behind the ears than the subject's modes put it, cm.
SKULL_BULGE_CM = 1.0
# The outline in each view matches the truth's this well after the refinement ...
IOU_AFTER = 0.97
# ... and the marks the fit started from still reproject within this (pixels).
MARKS_RMS_PX = 1.0
# The held inner face moves at most this on average (the RBF's smoothing; with the modes first,
# what the modes change there the RBF takes back only up to its smoothing), mm.
HELD_MOVE_MM = 0.15
# The head's top this far (pixels) below the image's edge, within the outline's reach.
FRAME_GAP_PX = 6


@dataclass(frozen=True, eq=False)
class Head:
    annotations: Annotations
    cameras: CameraSet
    truth: np.ndarray
    masks: dict[str, np.ndarray]
    start: FitResult


@pytest.fixture(scope="module")
def head(template: Template) -> Head:
    """A random subject whose back of the skull bulges out (behind the ears, where no landmark
    is), photographed from three views within 70 degrees; exact masks and marks."""
    made = make_scene(
        3,
        n_cameras=3,
        landmarks="ibug68",
        sigma_px=0.0,
        image_size=(384, 384),
        azimuth_range=(-70.0, 70.0),
        focal_range=(1000.0, 1500.0),
        hint_error_deg=0.0,
    )
    subject = made.truth.subject_vertices
    behind = np.clip((2.0 - template.vertices[:, 2]) / 6.0, 0.0, 1.0)
    behind[template.regions["head_and_neck"][1] :] = 0.0
    truth = subject + SKULL_BULGE_CM * behind[:, None] * template.vertex_normals(subject)
    cams = made.truth.camera_set()
    tris = head_triangles(template)
    masks = {v: rasterize(c, truth, tris).mask for v, c in cams.cameras.items()}
    start = fit_annotations(made.annotations, cams, template, smoothing=SMOOTHING, prior=PRIOR, refinements=2)
    return Head(made.annotations, cams, truth, masks, start)


@pytest.mark.parametrize("prior", [(), PRIOR], ids=["rbf", "modes-then-rbf"])
def test_the_outline_takes_the_person_shape(head: Head, template: Template, prior: tuple[str, ...]) -> None:
    refined = refine_with_silhouettes(
        head.annotations,
        template,
        head.cameras.cameras,
        head.masks,
        head.start,
        SilhouetteOptions(smoothing=SMOOTHING, prior=prior),
    )
    # The marks alone leave the skull as the modes guess it: the outline is visibly off.
    assert min(refined.iou_before.values()) < 0.95
    assert min(refined.iou_after.values()) >= IOU_AFTER
    above = silhouette_vertices(template)

    def error_mm(vertices: np.ndarray) -> float:
        return float(10 * np.linalg.norm(vertices[above] - head.truth[above], axis=1).mean())

    assert error_mm(refined.fit.vertices) < 0.85 * error_mm(head.start.vertices)
    assert refined.fit.stages[-1].name == f"silhouettes {SilhouetteOptions().rounds}"
    assert refined.fit.stages[-1].reprojection_rms_px < MARKS_RMS_PX
    # The marked vertices keep their targets; the outline only adds.
    assert set(head.start.targets) <= set(refined.fit.targets)
    # The inner face stays as the marks put it.
    held = template.region("narrow_face")[:: SilhouetteOptions().hold_every]
    moved = np.linalg.norm(refined.fit.vertices[held] - head.start.vertices[held], axis=1)
    assert 10 * moved.mean() < HELD_MOVE_MM
    assert all(n > 50 for n in refined.marks_per_round)


def test_marks_on_the_true_outline_do_not_move(head: Head, template: Template) -> None:
    tris = head_triangles(template)
    allowed = silhouette_vertices(template)
    for view, cam in head.cameras.cameras.items():
        own = rasterize(cam, head.truth, tris).mask
        marks = silhouette_marks(cam, head.truth, tris, own, allowed)
        assert len(marks.vertex) > 50
        assert np.median(marks.shift_px) <= 1.0, view
        assert np.all(allowed[marks.vertex])


def test_marks_point_outward_to_a_larger_person(head: Head, template: Template) -> None:
    """A person mask grown by 6 px everywhere: the marks above the chin point 6 px out."""
    import cv2

    tris = head_triangles(template)
    cam = head.cameras.cameras["view1"]
    own = rasterize(cam, head.truth, tris).mask
    grown = cv2.dilate(own.astype(np.uint8), cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (13, 13))) > 0
    marks = silhouette_marks(cam, head.truth, tris, grown, silhouette_vertices(template))
    assert np.median(marks.shift_px) == pytest.approx(6.0, abs=1.0)
    # Outward: each target lies outside the model's own coverage.
    xy = np.round(marks.target_px + 0.0).astype(int)
    outside = ~own[np.clip(xy[:, 1], 0, 383), np.clip(xy[:, 0], 0, 383)]
    assert outside.mean() > 0.9


def test_iou_of_the_truth_with_its_own_mask_is_one(head: Head, template: Template) -> None:
    cam = head.cameras.cameras["view0"]
    tris = head_triangles(template)
    chin = head.truth[template.landmarks68[8]]
    assert silhouette_iou(cam, head.truth, tris, head.masks["view0"], chin) == pytest.approx(1.0)
    assert silhouette_iou(cam, head.truth, tris, np.zeros_like(head.masks["view0"]), chin) == 0.0


def test_misuse_is_named(head: Head, template: Template) -> None:
    cams = head.cameras.cameras
    with pytest.raises(InputError, match="mask: expected shape"):
        silhouette_marks(
            cams["view0"],
            head.truth,
            head_triangles(template),
            np.zeros((10, 10), bool),
            silhouette_vertices(template),
        )
    with pytest.raises(InputError, match="no camera for view 'nope'"):
        refine_with_silhouettes(head.annotations, template, cams, {"nope": head.masks["view0"]}, head.start)
    with pytest.raises(InputError, match="no views"):
        refine_with_silhouettes(head.annotations, template, cams, {}, head.start)
    with pytest.raises(InputError, match="max_shift"):
        SilhouetteOptions(max_shift=0.0)
    with pytest.raises(InputError, match="hold: expected one of the template's regions"):
        refine_with_silhouettes(
            head.annotations, template, cams, head.masks, head.start, SilhouetteOptions(hold="nope")
        )


def test_points_on_the_outline_pull_the_nearest_contour_vertex(head: Head, template: Template) -> None:
    """The true jaw outline's points (the truth's lower-face contour generators, projected)
    become targets on their viewing rays for the start's contour vertices nearest them."""
    from facesynth.fit.silhouette import _contour_generator, _edges, outline_point_targets

    cam = head.cameras.cameras["view0"]
    tris = head_triangles(template)
    gen = _contour_generator(cam, head.truth, tris, *_edges(tris))
    lower = gen[(gen < template.regions["narrow_face"][1]) & (template.vertices[gen, 1] < 0.0)]
    points = cam.project(head.truth[lower[:: max(1, len(lower) // 12)]])
    points = np.vstack([points, [[np.nan, np.nan]]])  # a point left out is skipped
    targets = outline_point_targets(
        template, {"view0": cam}, head.start.vertices, {"view0": points, "nowhere": points}
    )
    assert 0 < len(targets) <= len(points) - 1
    vids = np.array(sorted(targets))
    assert np.all(template.vertices[vids, 1] < 0.0)
    # Each target lies on the ray of one of the points: it projects onto it.
    projected = cam.project(np.array([targets[v] for v in vids]))
    nearest = np.min(np.linalg.norm(projected[:, None, :] - points[None, :-1, :], axis=2), axis=1)
    assert np.all(nearest < 1e-6)


def test_hair_cut_off_by_the_frame_pulls_the_outline_to_the_edge(head: Head, template: Template) -> None:
    """The photograph's top edge a few pixels above the head, and the person (hair) going on
    from the head's top to it: with ``frame_bound`` the top's marks go out to the edge (the head
    ends beyond it), without it there are none there; the rest of the outline is the same."""
    tris = head_triangles(template)
    allowed = silhouette_vertices(template)
    cam = head.cameras.cameras["view1"]
    top = int(np.flatnonzero(rasterize(cam, head.truth, tris).mask.any(axis=1))[0])
    cam = cam.replace(cy=cam.cy - (top - FRAME_GAP_PX))  # the head's top FRAME_GAP_PX below the edge
    own = rasterize(cam, head.truth, tris).mask
    cols = np.flatnonzero(own[FRAME_GAP_PX + 2])
    person = own.copy()
    person[: FRAME_GAP_PX + 3, cols.min() : cols.max() + 1] = True  # hair up to the frame
    bound = silhouette_marks(cam, head.truth, tris, person, allowed, frame_bound=True)
    plain = silhouette_marks(cam, head.truth, tris, person, allowed, frame_bound=False)
    at_edge = bound.target_px[:, 1] < 1.0
    assert at_edge.sum() >= 3
    assert np.all(bound.model_px[at_edge, 1] < FRAME_GAP_PX + 3)  # marks of the head's top
    assert not np.any(plain.target_px[:, 1] < 1.0)
    common, i, j = np.intersect1d(bound.vertex, plain.vertex, return_indices=True)
    assert len(common) == len(plain.vertex)
    np.testing.assert_array_equal(bound.target_px[i], plain.target_px[j])
    # At the side, the person going on to the edge (long hair, a shoulder) bounds nothing: the
    # head's right side above the chin FRAME_GAP_PX from the right edge, the person on from it
    # to the edge there.
    chin_row = int(cam.project(head.truth[template.landmarks68[8]][None])[0, 1]) - 10
    extent = np.where(
        own[:chin_row].any(axis=1), own.shape[1] - 1 - np.argmax(own[:chin_row, ::-1], axis=1), -1
    )
    cam = cam.replace(cx=cam.cx + (cam.width - 1 - int(extent.max()) - FRAME_GAP_PX))
    own = rasterize(cam, head.truth, tris).mask
    side = own.copy()
    for row in np.flatnonzero(extent >= extent.max() - FRAME_GAP_PX):
        side[row, np.flatnonzero(own[row])[-1] :] = True
    sideways = silhouette_marks(cam, head.truth, tris, side, allowed, frame_bound=True)
    assert len(sideways.vertex) > 50
    unbound = silhouette_marks(cam, head.truth, tris, side, allowed, frame_bound=False)
    np.testing.assert_array_equal(sideways.vertex, unbound.vertex)
    np.testing.assert_array_equal(sideways.target_px, unbound.target_px)


def test_a_ray_out_through_the_side_near_a_top_corner_bounds_nothing() -> None:
    from facesynth.fit.silhouette import _person_edge

    mask = np.zeros((100, 100), dtype=bool)
    mask[:60, :60] = True  # the person fills the top-left corner
    up = np.array([[0.0, -1.0]])
    side = np.array([[-0.9, -0.44]]) / np.hypot(0.9, 0.44)
    starts = np.array([[30.0, 10.0]])
    assert _person_edge(mask, starts, up, 30.0, frame_bound=True)[0] == pytest.approx(10.0, abs=0.6)
    assert np.isnan(_person_edge(mask, starts, up, 30.0)[0])
    assert np.isnan(_person_edge(mask, np.array([[3.0, 10.0]]), side, 30.0, frame_bound=True)[0])
