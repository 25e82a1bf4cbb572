"""Rotations: the cross-product operator, Rodrigues' formula and its inverse, view rotations.

All functions accept a single item or a batch along leading axes (``(..., 3)`` vectors,
``(..., 3, 3)`` matrices) and are vectorised.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from facesynth.typing import F64

__all__ = [
    "angle_between_deg",
    "rodrigues",
    "rotation_angle_deg",
    "rotation_log",
    "skew",
    "so3_left_jacobian",
    "view_rotation",
]

# Below this angle (radians) the series expansions replace sin/cos quotients, which lose all
# precision near zero.
_SMALL_ANGLE = 1e-6


def skew(v: ArrayLike) -> F64:
    """The cross-product operator ``X(v)`` of the paper's Eq. (9): ``X(v) @ u == cross(v, u)``.

    Args:
        v: (..., 3) vectors.
    Returns:
        (..., 3, 3) skew-symmetric matrices.
    """
    a = np.asarray(v, dtype=np.float64)
    out = np.zeros((*a.shape[:-1], 3, 3))
    out[..., 0, 1] = -a[..., 2]
    out[..., 0, 2] = a[..., 1]
    out[..., 1, 0] = a[..., 2]
    out[..., 1, 2] = -a[..., 0]
    out[..., 2, 0] = -a[..., 1]
    out[..., 2, 1] = a[..., 0]
    return out


def rodrigues(v: ArrayLike) -> F64:
    """Rotation matrix of the rotation vector ``v = theta * n`` by Rodrigues' formula (Eq. 8).

    ``R = I + sin(theta) X(n) + (1 - cos(theta)) X(n)^2``.

    Args:
        v: (..., 3) rotation vectors (axis times angle in radians).
    Returns:
        (..., 3, 3) rotation matrices.
    """
    a = np.asarray(v, dtype=np.float64)
    theta = np.linalg.norm(a, axis=-1)
    small = theta < _SMALL_ANGLE
    safe = np.where(small, 1.0, theta)
    # sin(t)/t and (1-cos(t))/t^2 with their Taylor series near zero.
    s1 = np.where(small, 1.0 - theta**2 / 6.0, np.sin(safe) / safe)
    s2 = np.where(small, 0.5 - theta**2 / 24.0, (1.0 - np.cos(safe)) / safe**2)
    k = skew(a)
    eye = np.broadcast_to(np.eye(3), k.shape)
    return eye + s1[..., None, None] * k + s2[..., None, None] * (k @ k)  # type: ignore[no-any-return]


def so3_left_jacobian(v: ArrayLike) -> F64:
    """Left Jacobian ``J_l(v)`` of SO(3): ``d/dv [rodrigues(v) @ u] = -skew(rodrigues(v) @ u) @ J_l(v)``.

    ``J_l = I + (1 - cos t)/t^2 X(v) + (t - sin t)/t^3 X(v)^2`` (e.g. Barfoot, *State Estimation
    for Robotics*, Eq. 7.77a).
    """
    a = np.asarray(v, dtype=np.float64)
    theta = np.linalg.norm(a, axis=-1)
    small = theta < _SMALL_ANGLE
    safe = np.where(small, 1.0, theta)
    c1 = np.where(small, 0.5 - theta**2 / 24.0, (1.0 - np.cos(safe)) / safe**2)
    c2 = np.where(small, 1.0 / 6.0 - theta**2 / 120.0, (safe - np.sin(safe)) / safe**3)
    k = skew(a)
    eye = np.broadcast_to(np.eye(3), k.shape)
    return eye + c1[..., None, None] * k + c2[..., None, None] * (k @ k)  # type: ignore[no-any-return]


def rotation_log(R: ArrayLike) -> F64:
    """Rotation vector of a rotation matrix (inverse of :func:`rodrigues`), angle in [0, pi].

    Uses the quaternion route via :mod:`scipy.spatial.transform`, which stays accurate near
    0 and pi where the trace formula does not.
    """
    from scipy.spatial.transform import Rotation

    m = np.asarray(R, dtype=np.float64)
    flat = m.reshape(-1, 3, 3)
    vecs = Rotation.from_matrix(flat).as_rotvec()
    return vecs.reshape((*m.shape[:-2], 3))


def rotation_angle_deg(R_a: ArrayLike, R_b: ArrayLike) -> F64:
    """Angle in degrees of the relative rotation ``R_a @ R_b.T`` (geodesic distance on SO(3))."""
    a = np.asarray(R_a, dtype=np.float64)
    b = np.asarray(R_b, dtype=np.float64)
    rel = a @ np.swapaxes(b, -1, -2)
    return np.degrees(np.linalg.norm(rotation_log(rel), axis=-1))  # type: ignore[no-any-return]


def angle_between_deg(u: ArrayLike, v: ArrayLike) -> F64:
    """Angle in degrees between vectors ``u`` and ``v`` along the last axis."""
    a = np.asarray(u, dtype=np.float64)
    b = np.asarray(v, dtype=np.float64)
    cross = np.linalg.norm(np.cross(a, b), axis=-1)
    dot = np.sum(a * b, axis=-1)
    return np.degrees(np.arctan2(cross, dot))  # type: ignore[no-any-return]


def view_direction(azimuth_deg: ArrayLike, elevation_deg: ArrayLike) -> F64:
    """Unit vector from the subject toward a camera at the given view hint.

    Azimuth turns from the front (+z, 0 deg) toward the subject's left (+x, positive); elevation
    is positive from above (DESIGN.md, "View hint").
    """
    az = np.radians(np.asarray(azimuth_deg, dtype=np.float64))
    el = np.radians(np.asarray(elevation_deg, dtype=np.float64))
    return np.stack([np.cos(el) * np.sin(az), np.sin(el), np.cos(el) * np.cos(az)], axis=-1)


def view_rotation(azimuth_deg: float, elevation_deg: float = 0.0, roll_deg: float = 0.0) -> F64:
    """World-to-camera rotation ``R_cam_world`` of a camera looking at the subject from a view hint.

    The camera sits along :func:`view_direction` and looks back at the origin, with the image's
    up direction (−y_cam) as close to world +y as the view allows, then rolled by ``roll_deg``
    about its optical axis (positive turns the image content clockwise). At azimuth 0 the
    camera frame is ``x_cam = +x``, ``y_cam = −y``, ``z_cam = −z``.
    """
    d = view_direction(azimuth_deg, elevation_deg)
    z_cam = -d
    up = np.array([0.0, 1.0, 0.0])
    x_cam = np.cross(-up, z_cam)
    norm = np.linalg.norm(x_cam)
    # Looking straight up or down, any horizontal x works.
    x_cam = np.array([1.0, 0.0, 0.0]) if norm < 1e-9 else x_cam / norm
    y_cam = np.cross(z_cam, x_cam)
    R = np.stack([x_cam, y_cam, z_cam])
    if roll_deg:
        R = rodrigues(np.array([0.0, 0.0, np.radians(roll_deg)])) @ R
    return R
