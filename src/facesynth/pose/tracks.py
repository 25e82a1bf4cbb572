"""Feature tracks: the same physical points found in several photographs (beyond the paper).

The paper's pose recovery (§2.1) uses a few dozen hand-marked feature points. Detected
landmarks are fewer than that in effect: they are semantic points (an eyebrow's end, the tip of
the nose) whose detected position slides with the view by a pixel or more, and the pose stage
holds them near the template's shape, so the recovered cameras inherit the template's depth. On
16 renders of the LPS scan from -35 to +35 deg the landmark cameras were up to 13 deg off in
relative rotation with a focal length 22 % long, and still reprojected the landmarks well: the
angles between the views trade off against the depth of the face.

Skin, stubble, hair and eyelashes carry thousands of small features that *are* the same surface
point in every photograph. :func:`find_tracks` finds them: SIFT features (Lowe 2004) of each
photograph inside a region (the head's projection), matched between every pair of photographs
by Lowe's ratio test, each pair's matches verified by a fundamental matrix found by MAGSAC++
(Barath et al. 2020; ``cv2.findFundamentalMat``, which uses no camera at all), and the pairwise
matches joined into tracks (connected components; a component with two features in one
photograph is inconsistent and dropped). :func:`facesynth.pose.track_bundle.refine_with_tracks`
then adjusts the cameras to them.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import cv2
import numpy as np
import scipy.sparse
from numpy.typing import NDArray
from scipy.sparse.csgraph import connected_components

from facesynth.errors import InputError
from facesynth.pose.place import PlaceOptions, _detector, _features
from facesynth.typing import F64, I64

__all__ = ["FeatureTracks", "TrackOptions", "find_tracks"]

TRACK_SEED = 20261220


@dataclass(frozen=True)
class TrackOptions:
    """How :func:`find_tracks` detects, matches and verifies.

    Attributes:
        features: at most this many SIFT features per photograph (inside its region).
        work_side: photographs are detected at this longer side (pixels), scaled up or down
            (skin's features are found only in an enlarged small photograph).
        ratio: Lowe's ratio test.
        epipolar_px: a match farther than this from its epipolar line (Sampson distance, at the
            working size) is not verified.
        min_matches: a pair of photographs with fewer verified matches shares nothing.
        max_tracks: the longest tracks are kept, up to this many (the bundle adjustment's cost
            grows with them; a few thousand fix a handful of cameras many times over).
    """

    features: int = 4000
    work_side: int = 1024
    ratio: float = 0.75
    epipolar_px: float = 2.0
    min_matches: int = 20
    max_tracks: int = 3000

    def __post_init__(self) -> None:
        for name in ("features", "work_side", "min_matches", "max_tracks"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= 8):
                raise InputError(f"{name}: expected an integer of at least 8, got {value!r}")
        if not 0.0 < self.ratio < 1.0:
            raise InputError(f"ratio: expected a number in (0, 1), got {self.ratio!r}")
        if not (np.isfinite(self.epipolar_px) and self.epipolar_px > 0):
            raise InputError(f"epipolar_px: expected a positive distance, got {self.epipolar_px!r}")


@dataclass(frozen=True, eq=False)
class FeatureTracks:
    """Tracks of features over photographs, as observations.

    Attributes:
        image_names: the photographs, in the order ``obs_image`` indexes.
        obs_image: (M,) int64 photograph of each observation.
        obs_track: (M,) int64 track of each observation (0 .. n_tracks-1); every track has
            observations in at least two photographs, at most one in each.
        obs_xy: (M, 2) float64 pixel positions in their photograph.
        pairs: "a|b" -> verified matches between photographs a and b (what joined them).
    """

    image_names: tuple[str, ...]
    obs_image: I64
    obs_track: I64
    obs_xy: F64
    pairs: Mapping[str, int]

    @classmethod
    def none(cls, image_names: tuple[str, ...]) -> FeatureTracks:
        """No tracks over ``image_names``."""
        empty = np.zeros(0, dtype=np.int64)
        return cls(image_names, empty, empty, np.zeros((0, 2)), {})

    @property
    def n_tracks(self) -> int:
        return int(self.obs_track.max()) + 1 if len(self.obs_track) else 0

    def lengths(self) -> I64:
        """(n_tracks,) photographs each track is seen in."""
        return np.bincount(self.obs_track, minlength=self.n_tracks)


def _verified(
    xy_a: F64,
    desc_a: NDArray[np.float32],
    xy_b: F64,
    desc_b: NDArray[np.float32],
    scale: float,
    opts: TrackOptions,
) -> NDArray[np.int64]:
    """(N, 2) indices of matches between two photographs that pass the ratio test and agree
    with one epipolar geometry."""
    if len(desc_a) < 2 or len(desc_b) < 2:
        return np.zeros((0, 2), dtype=np.int64)
    matcher = cv2.FlannBasedMatcher({"algorithm": 1, "trees": 4}, {"checks": 64})
    knn = matcher.knnMatch(desc_a, desc_b, k=2)
    good = np.array(
        [
            (m[0].queryIdx, m[0].trainIdx)
            for m in knn
            if len(m) == 2 and m[0].distance < opts.ratio * m[1].distance
        ],
        dtype=np.int64,
    ).reshape(-1, 2)
    if len(good) < opts.min_matches:
        return np.zeros((0, 2), dtype=np.int64)
    # RANSAC sees working-size pixels: the threshold means the same at every photograph size.
    F, inliers = cv2.findFundamentalMat(
        xy_a[good[:, 0]] * scale, xy_b[good[:, 1]] * scale, cv2.USAC_MAGSAC, opts.epipolar_px, 0.9999, 10000
    )
    # OpenCV gives an empty matrix (or None) when no geometry is found.
    inl = np.asarray(inliers, dtype=bool).ravel()
    if np.size(F) == 0 or inl.size != len(good):
        return np.zeros((0, 2), dtype=np.int64)
    kept = good[inl]
    return kept if len(kept) >= opts.min_matches else np.zeros((0, 2), dtype=np.int64)


def find_tracks(
    images: Mapping[str, NDArray[np.floating]],
    regions: Mapping[str, NDArray[np.bool_]] | None = None,
    options: TrackOptions | None = None,
) -> FeatureTracks:
    """Feature tracks over ``images`` (the module's steps).

    Args:
        images: name -> (H, W, 3) float RGB in [0, 1]; at least two.
        regions: name -> (H, W) bool where features are looked for (the head's projection:
            features of a background that does not move with the head would agree with no
            camera of it); the whole photograph where absent.
        options: detection and matching settings.

    Raises:
        InputError: fewer than two photographs, a region of the wrong shape.
    """
    opts = TrackOptions() if options is None else options
    names = tuple(images)
    if len(names) < 2:
        raise InputError(f"images: feature tracks need at least 2 photographs, got {len(names)}")
    # RANSAC and FLANN draw from OpenCV's global generator: seeded here, the same photographs
    # give the same tracks whatever ran before in the process (a resumed build, a test).
    cv2.setRNGSeed(TRACK_SEED)
    detector = _detector(PlaceOptions(features=opts.features))
    xy: list[F64] = []
    desc: list[NDArray[np.float32]] = []
    scales: list[float] = []
    for name in names:
        img = np.asarray(images[name])
        if img.ndim != 3 or img.shape[2] != 3:
            raise InputError(f"images[{name!r}]: expected an (H, W, 3) image, got shape {img.shape}")
        region = None if regions is None else regions.get(name)
        if region is not None and region.shape != img.shape[:2]:
            raise InputError(f"regions[{name!r}]: expected shape {img.shape[:2]}, got {region.shape}")
        p, d = _features(detector, img, region, opts.work_side)
        xy.append(p)
        desc.append(np.zeros((0, 128), np.float32) if d is None else d)
        scales.append(opts.work_side / max(img.shape[:2]))
    first = np.cumsum([0] + [len(p) for p in xy])
    edges: list[NDArray[np.int64]] = []
    pairs: dict[str, int] = {}
    for a in range(len(names)):
        for b in range(a + 1, len(names)):
            scale = min(scales[a], scales[b])
            kept = _verified(xy[a], desc[a], xy[b], desc[b], scale, opts)
            if len(kept):
                pairs[f"{names[a]}|{names[b]}"] = len(kept)
                edges.append(np.stack([kept[:, 0] + first[a], kept[:, 1] + first[b]], axis=1))
    if not edges:
        return FeatureTracks.none(names)
    e = np.concatenate(edges)
    n = int(first[-1])
    graph = scipy.sparse.coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    node_image = np.repeat(np.arange(len(names)), np.diff(first))
    used = np.zeros(n, dtype=bool)
    used[e.ravel()] = True
    nodes = np.nonzero(used)[0]
    comp = label[nodes]
    size = np.bincount(comp, minlength=label.max() + 1)
    # A component with two features in one photograph joined two different points somewhere.
    per_image = np.unique(np.stack([comp, node_image[nodes]], axis=1), axis=0)
    distinct = np.bincount(per_image[:, 0], minlength=label.max() + 1)
    good = (size >= 2) & (distinct == size)
    # The longest tracks first, up to max_tracks.
    ids = np.nonzero(good)[0]
    ids = ids[np.argsort(-size[ids], kind="stable")][: opts.max_tracks]
    new_id = np.full(label.max() + 1, -1, dtype=np.int64)
    new_id[ids] = np.arange(len(ids))
    keep = new_id[comp] >= 0
    nodes, comp = nodes[keep], comp[keep]
    order = np.lexsort((node_image[nodes], new_id[comp]))
    nodes = nodes[order]
    all_xy = np.concatenate(xy)
    return FeatureTracks(
        image_names=names,
        obs_image=node_image[nodes].astype(np.int64),
        obs_track=new_id[label[nodes]],
        obs_xy=all_xy[nodes],
        pairs=pairs,
    )
