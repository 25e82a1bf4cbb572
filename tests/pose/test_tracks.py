"""Feature tracks between renders of the LPS scan: the same surface points in every view."""

from __future__ import annotations

import numpy as np
import pytest

from facesynth.camera import Camera
from facesynth.errors import InputError
from facesynth.pose import FeatureTracks, TrackOptions, find_tracks
from tests.pose.helpers import render_lps

pytestmark = pytest.mark.slow

SIZE = 384
VIEWS = {"left": (-25.0, 5.0), "front": (0.0, -4.0), "right": (25.0, 6.0)}
# A track's observations, triangulated with the true cameras, reproject this near (pixels).
MAX_TRACK_PX = 1.0

Renders = tuple[dict[str, np.ndarray], dict[str, np.ndarray], dict[str, Camera]]


@pytest.fixture(scope="module")
def renders() -> Renders:
    images, covers, cams = {}, {}, {}
    for name, (az, el) in VIEWS.items():
        photo, covers[name] = render_lps(az, el, SIZE, background=(0.5, 0.5, 0.5))
        images[name], cams[name] = photo.image, photo.camera
    return images, covers, cams


def _reprojection(tracks: FeatureTracks, cams: dict[str, Camera]) -> np.ndarray:
    """Per observation, the distance to its track's point triangulated with the true cameras."""
    errors = []
    for k in range(tracks.n_tracks):
        sel = tracks.obs_track == k
        names = [tracks.image_names[i] for i in tracks.obs_image[sel]]
        A = []
        for n, (x, y) in zip(names, tracks.obs_xy[sel], strict=True):
            P = cams[n].K @ np.hstack([cams[n].R, cams[n].t[:, None]])
            A += [x * P[2] - P[0], y * P[2] - P[1]]
        h = np.linalg.svd(np.array(A))[2][-1]
        X = h[:3] / h[3]
        errors += [
            np.linalg.norm(cams[n].project(X[None])[0] - xy)
            for n, xy in zip(names, tracks.obs_xy[sel], strict=True)
        ]
    return np.array(errors)


def test_tracks_are_the_same_surface_points(renders: Renders) -> None:
    images, covers, cams = renders
    tracks = find_tracks(images, covers)
    assert tracks.n_tracks >= 200
    assert set(tracks.pairs) == {"left|front", "left|right", "front|right"}
    assert tracks.lengths().min() >= 2
    # At most one observation of a track per photograph.
    pairs = np.stack([tracks.obs_track, tracks.obs_image], axis=1)
    assert len(np.unique(pairs, axis=0)) == len(pairs)
    err = _reprojection(tracks, cams)
    assert np.mean(err < MAX_TRACK_PX) > 0.95


def test_regions_limit_where_features_are_looked_for(renders: Renders) -> None:
    images, covers, _ = renders
    left_half = {n: c & (np.arange(SIZE)[None, :] < SIZE // 2) for n, c in covers.items()}
    tracks = find_tracks(images, left_half, TrackOptions(max_tracks=100))
    assert 0 < tracks.n_tracks <= 100
    assert np.all(tracks.obs_xy[:, 0] < SIZE // 2 + 1)


def test_bad_input_is_refused(renders: Renders) -> None:
    images, covers, _ = renders
    with pytest.raises(InputError, match="at least 2"):
        find_tracks({"front": images["front"]})
    with pytest.raises(InputError, match="regions"):
        find_tracks(images, {"front": covers["front"][:10]})
    with pytest.raises(InputError, match="ratio"):
        TrackOptions(ratio=1.5)


def test_the_same_photographs_give_the_same_tracks(renders: Renders) -> None:
    # Whatever ran before (RANSAC and FLANN draw from OpenCV's global generator).
    images, covers, _ = renders
    first = find_tracks(images, covers, TrackOptions(max_tracks=200))
    second = find_tracks(images, covers, TrackOptions(max_tracks=200))
    assert np.array_equal(first.obs_xy, second.obs_xy)
    assert np.array_equal(first.obs_track, second.obs_track)
