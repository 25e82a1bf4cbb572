"""Placing a photograph by the head's outline, when nothing in it matches the others (beyond the
paper).

A view from behind shares almost no features with the profiles (the LPS scan's bald skull:
21 of 2,106 SIFT and ASIFT matches agree on a camera, :mod:`facesynth.pose.place`), yet its
outline says where it was taken from: the skull, the ears and the neck seen from behind have a
shape the fitted model also has. So:

1. The person is cut from the photograph by colour alone: the colour histograms of the person
   and of the background in the photographs already placed (their person masks; one
   background behind them all, as in a turntable capture) classify its pixels
   (:func:`facesynth.masks.colour.person_probability_from`); the largest region, holes filled.
   A mask the user drew for it is taken as it is instead.
2. Cameras around the head at the others' distance, looking at the head's centre with their
   up direction, are tried on a grid of azimuths and elevations, except within
   :data:`AWAY_DEG` of a placed camera (a photograph taken there would have shown the face or
   matched the others), each scored by the intersection over union of the model's coverage and
   the person above the chin (:func:`facesynth.fit.silhouette.silhouette_iou`).
3. The best is refined (Nelder-Mead over azimuth, elevation, roll, distance and a shift in the
   image) on the same score.

A head's outline from behind is nearly left-right symmetric: an outline far from the best
(more than :data:`DISTINCT_DEG`) that fits as well means the photograph cannot be told from its
mirror image, and it is not placed. Nor is one whose outline fits worse than
:data:`MIN_IOU`. The camera is good to a few degrees: enough for the back of the head's
texture and outline, not for detail.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy import ndimage
from scipy.optimize import minimize

from facesynth.camera import Camera
from facesynth.errors import InputError
from facesynth.fit.silhouette import silhouette_iou
from facesynth.images import Photo
from facesynth.masks.colour import person_probability_from
from facesynth.rotation import view_direction, view_rotation
from facesynth.typing import F64, B

__all__ = ["AWAY_DEG", "MIN_IOU", "OutlinePlacement", "person_by_colour", "place_by_outline"]

# Candidates this near a placed camera's direction (degrees) are not tried.
AWAY_DEG = 35.0
# The grid of candidates: azimuths every AZIMUTH_STEP_DEG, these elevations (degrees).
AZIMUTH_STEP_DEG = 10.0
ELEVATIONS_DEG = (-20.0, -10.0, 0.0, 10.0, 20.0)
# The outline from behind says little about the camera's height (tilted up or down, the model's
# generic skull and neck trade against it: 12 deg off on the LPS scan fitted from the front and
# one profile, the true camera's outline fitting at 0.90 against 0.96), while a photographer
# walking around a person keeps about the height of the other photographs: the score loses this
# much per square degree of elevation away from theirs.
ELEVATION_PRIOR = 0.0005
# An outline that overlaps the person less than this (IoU above the chin) does not place.
MIN_IOU = 0.85
# A candidate this far (degrees) from the best that scores within AMBIGUOUS_IOU of it makes the
# placement ambiguous.
DISTINCT_DEG = 40.0
AMBIGUOUS_IOU = 0.01
# The search runs on the photograph scaled to this longer side (pixels).
WORK_SIDE = 192


@dataclass(frozen=True, eq=False)
class OutlinePlacement:
    """Where :func:`place_by_outline` placed a photograph, or why not.

    Attributes:
        camera: the camera (the photograph's own resolution), None when not placed.
        iou: the model's outline against the person's there (IoU above the chin).
        runner_up_iou: the best score more than :data:`DISTINCT_DEG` away from it.
        person: (H, W) bool, the person cut by colour.
        failure: why it was not placed (None when it was).
    """

    camera: Camera | None
    iou: float
    runner_up_iou: float
    person: B
    failure: str | None = None

    def report(self) -> dict[str, object]:
        """What it measured, for ``placed.json``."""
        return {
            "features": "outline",
            "iou": round(self.iou, 4),
            "runner_up_iou": round(self.runner_up_iou, 4),
        }


def person_by_colour(image: NDArray[np.floating], references: Sequence[tuple[NDArray[np.floating], B]]) -> B:
    """(H, W) bool, the person in ``image`` by the colours of the person and the background in
    ``references`` ((image, person mask) pairs): the largest region where the person is the more
    likely, opened and closed over 1 % of the image's side, holes filled."""
    img = np.asarray(image, dtype=np.float64)
    prob = person_probability_from(img, references)
    smooth = cv2.GaussianBlur(np.ascontiguousarray(prob), (0, 0), max(1.0, 0.005 * max(img.shape[:2])))
    r = max(1, round(0.01 * max(img.shape[:2])))
    disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    opened = cv2.morphologyEx((smooth > 0.5).astype(np.uint8), cv2.MORPH_OPEN, disc)
    labels, n = ndimage.label(cv2.morphologyEx(opened, cv2.MORPH_CLOSE, disc))
    if n == 0:
        return np.zeros(img.shape[:2], dtype=bool)
    sizes = np.bincount(labels.ravel())[1:]
    out: B = ndimage.binary_fill_holes(labels == 1 + int(np.argmax(sizes)))
    return out


@dataclass(frozen=True)
class _Frame:
    """The placed cameras' setting: the head's centre, their up, azimuth 0 and distance."""

    centre: F64
    up: F64
    forward: F64
    side: F64
    distance: float
    directions: F64  # (K, 3) unit directions from the centre to the placed cameras
    elevation_deg: float  # their mean elevation about the head's centre

    def camera(self, params: F64, focal: float, width: int, height: int) -> Camera:
        """The camera at (azimuth, elevation, roll in degrees, log distance ratio, shift x, y
        as fractions of the image's side)."""
        az, el, roll, log_d, sx, sy = params
        # The view hint's camera (rotation.view_rotation: x left, y up, z front) in this frame.
        basis = np.stack([self.side, self.up, self.forward], axis=1)
        R = view_rotation(az, el, roll) @ basis.T
        position = self.centre + self.distance * np.exp(log_d) * (basis @ view_direction(az, el))
        side = max(width, height)
        return Camera(
            R=R,
            t=-R @ position,
            f=focal,
            cx=(width - 1) / 2.0 + sx * side,
            cy=(height - 1) / 2.0 + sy * side,
            width=width,
            height=height,
        )

    def direction(self, az: float, el: float) -> F64:
        """(3,) the unit direction from the head's centre toward (azimuth, elevation)."""
        out: F64 = np.stack([self.side, self.up, self.forward], axis=1) @ view_direction(az, el)
        return out

    def angle_to_placed_deg(self, az: float, el: float) -> float:
        """The angle (degrees) from (azimuth, elevation) to the nearest placed camera."""
        return float(_degrees(self.directions @ self.direction(az, el)).min())

    def angle_deg(self, az0: float, el0: float, az1: float, el1: float) -> float:
        """The angle (degrees) between two directions (azimuth, elevation)."""
        return float(_degrees(self.direction(az0, el0) @ self.direction(az1, el1)))


def _degrees(cos: F64 | float) -> F64:
    out: F64 = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    return out


def _frame(vertices: F64, triangles: NDArray[np.integer], placed: Sequence[Photo]) -> _Frame:
    centre = vertices[np.unique(np.asarray(triangles))].mean(axis=0)
    ups = np.array([-p.camera.R[1] for p in placed])
    up = ups.mean(axis=0)
    up /= np.linalg.norm(up)
    to = np.array([p.camera.centre - centre for p in placed])
    distance = float(np.median(np.linalg.norm(to, axis=1)))
    flat = to - np.outer(to @ up, up)
    forward = flat.mean(axis=0)
    if np.linalg.norm(forward) < 1e-9 * distance:
        forward = flat[0]
    forward /= np.linalg.norm(forward)
    side = np.cross(up, forward)
    directions = to / np.linalg.norm(to, axis=1, keepdims=True)
    elevation = float(np.degrees(np.arcsin(np.clip(directions @ up, -1.0, 1.0))).mean())
    return _Frame(centre, up, forward, side, distance, directions, elevation)


def place_by_outline(
    image: NDArray[np.floating],
    vertices: F64,
    triangles: NDArray[np.int64],
    chin: F64,
    placed: Sequence[Photo],
    *,
    focal_px: float,
    person: NDArray[np.bool_] | None = None,
) -> OutlinePlacement:
    """Recover the camera of ``image`` from its person's outline (the module's steps).

    Args:
        image: (H, W, 3) float RGB in [0, 1], the photograph to place.
        vertices: (V, 3) the model fitted to the placed photographs, their frame.
        triangles: (T, 3) its outer head surface.
        chin: (3,) the model's chin (the outline is compared above it).
        placed: the photographs with cameras and person masks (at least one with a mask,
            unless ``person`` is given).
        focal_px: the photograph's focal length in its own pixels.
        person: (H, W) bool, the person in ``image`` when known (a mask the user drew): used
            instead of the cut by colour.

    Raises:
        InputError: no placed photograph with a person mask (and no ``person``), a focal
            length that is not positive, a bad image or ``person``.
    """
    img = np.asarray(image, dtype=np.float64)
    if img.ndim != 3 or img.shape[2] != 3:
        raise InputError(f"image: expected an (H, W, 3) image, got shape {img.shape}")
    if not (np.isfinite(focal_px) and focal_px > 0):
        raise InputError(f"focal_px: expected a positive focal length, got {focal_px!r}")
    h, w = img.shape[:2]
    if person is None:
        refs = [(p.image, p.mask) for p in placed if p.mask is not None]
        if not refs:
            raise InputError("placed: no photograph with a person mask to learn the colours from")
        person = person_by_colour(img, refs)
    elif np.shape(person) != (h, w):
        raise InputError(f"person: expected a ({h}, {w}) mask, got shape {np.shape(person)}")
    person = np.asarray(person, dtype=bool)
    if person.sum() < 0.01 * h * w:
        return OutlinePlacement(None, 0.0, 0.0, person, failure="no person found by colour")
    frame = _frame(vertices, triangles, placed)
    scale = min(1.0, WORK_SIDE / max(h, w))
    sw, sh = max(1, round(w * scale)), max(1, round(h * scale))
    small = cv2.resize(person.astype(np.uint8), (sw, sh), interpolation=cv2.INTER_NEAREST).astype(bool)
    f_small = focal_px * scale

    def overlap(params: F64) -> float:
        cam = frame.camera(params, f_small, sw, sh)
        try:
            iou = silhouette_iou(cam, vertices, triangles, small, chin)
        except InputError:  # the chin behind the camera
            return 0.0
        return 0.0 if not np.isfinite(iou) else iou

    def score(params: F64) -> float:
        return overlap(params) - ELEVATION_PRIOR * float(params[1] - frame.elevation_deg) ** 2

    grid = [
        (az, el)
        for az in np.arange(0.0, 360.0, AZIMUTH_STEP_DEG)
        for el in ELEVATIONS_DEG
        if frame.angle_to_placed_deg(az, el) >= AWAY_DEG
    ]
    if not grid:
        return OutlinePlacement(None, 0.0, 0.0, person, failure="every direction is near a placed camera")
    scores = np.array([score(np.array([az, el, 0.0, 0.0, 0.0, 0.0])) for az, el in grid])
    best = int(np.argmax(scores))
    start = np.array([*grid[best], 0.0, 0.0, 0.0, 0.0])
    steps = np.diag([AZIMUTH_STEP_DEG / 2, 5.0, 5.0, 0.05, 0.02, 0.02])
    found = minimize(  # type: ignore[call-overload]  # scipy-stubs: options as a plain dict
        lambda p: -score(p),
        start,
        method="Nelder-Mead",
        options={
            "initial_simplex": np.vstack([start, start + steps]),
            "xatol": 0.2,
            "fatol": 1e-4,
            "maxfev": 400,
        },
    )
    params = found.x if -found.fun >= scores[best] else start
    iou = overlap(params)
    az0, el0 = params[0], params[1]
    far = [k for k, (az, el) in enumerate(grid) if frame.angle_deg(az, el, az0, el0) > DISTINCT_DEG]
    second = max(far, key=lambda k: scores[k], default=None)
    runner_up = 0.0 if second is None else overlap(np.array([*grid[second], 0.0, 0.0, 0.0, 0.0]))
    prior = ELEVATION_PRIOR * float(params[1] - frame.elevation_deg) ** 2
    ambiguous = second is not None and scores[second] >= iou - prior - AMBIGUOUS_IOU
    camera = frame.camera(params, focal_px, w, h)
    if iou < MIN_IOU:
        return OutlinePlacement(
            None, iou, runner_up, person, failure=f"the outline fits at best {iou:.2f} (IoU; below {MIN_IOU})"
        )
    if ambiguous:
        return OutlinePlacement(
            None, iou, runner_up, person,
            failure=f"the outline fits as well from elsewhere (IoU {iou:.3f} and {runner_up:.3f}): ambiguous",
        )  # fmt: skip
    return OutlinePlacement(camera, iou, runner_up, person)
