import json

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from facesynth.camera import Camera, PaperParams
from facesynth.camera_file import CameraSet, load_cameras, save_cameras
from facesynth.errors import CameraError, FormatError
from facesynth.rotation import rodrigues, view_rotation

PIXEL_TOL = 1e-9


def make_camera(az: float = 15.0, f: float = 1500.0, distance: float = 60.0) -> Camera:
    R = view_rotation(az, 5.0, 3.0)
    centre = distance * np.array([np.sin(np.radians(az)), 0.1, np.cos(np.radians(az))])
    return Camera.centred(R, -R @ centre, f, 1024, 768)


def test_projection_follows_the_opencv_convention() -> None:
    cam = Camera(R=np.eye(3), t=np.array([0.0, 0.0, 10.0]), f=100.0, cx=50.0, cy=40.0, width=101, height=81)
    px = cam.project(np.array([[1.0, 2.0, 0.0], [0.0, 0.0, 10.0]]))
    np.testing.assert_allclose(px, [[60.0, 60.0], [50.0, 40.0]])
    assert Camera.centred(np.eye(3), np.zeros(3), 10.0, 1024, 1024).cx == 511.5


def test_points_behind_the_camera_have_no_image() -> None:
    cam = make_camera()
    behind = cam.centre - 5.0 * cam.optical_axis
    assert np.all(np.isnan(cam.project(behind[None])))
    assert cam.depth(behind[None])[0] < 0


@given(
    st.floats(-80, 80),
    st.floats(300.0, 6000.0),
    st.floats(20.0, 300.0),
)
def test_paper_parametrization_round_trips_and_projects_alike(az: float, f: float, d: float) -> None:
    cam = make_camera(az, f, d)
    p = cam.to_paper()
    assert p.eta == pytest.approx(1.0 / cam.t[2])
    assert p.s == pytest.approx(f * p.eta)
    back = Camera.from_paper(p, cam.cx, cam.cy, cam.width, cam.height)
    np.testing.assert_allclose(back.R, cam.R)
    np.testing.assert_allclose(back.t, cam.t, rtol=1e-12)
    assert back.f == pytest.approx(cam.f, rel=1e-12)
    # Eq. (1) rewritten with (s, eta): x = s (r_x.p + t_x) / (1 + eta r_z.p).
    pts = np.random.default_rng(0).normal(0.0, 8.0, (10, 3))
    x = p.s * (pts @ p.R[0] + p.tx) / (1.0 + p.eta * (pts @ p.R[2])) + cam.cx
    np.testing.assert_allclose(x, cam.project(pts)[:, 0], atol=1e-6)


def test_world_change_leaves_images_unchanged() -> None:
    cam = make_camera()
    pts = np.random.default_rng(1).normal(0.0, 5.0, (20, 3))
    Q, tau, scale = rodrigues([0.3, -0.2, 0.1]), np.array([1.0, -2.0, 3.0]), 1.7
    moved = cam.transformed(scale, Q, tau)
    np.testing.assert_allclose(moved.project(scale * pts @ Q.T + tau), cam.project(pts), atol=PIXEL_TOL)


def test_ray_directions_pass_through_the_projected_points() -> None:
    cam = make_camera()
    pts = np.random.default_rng(2).normal(0.0, 5.0, (5, 3))
    d = cam.ray_directions(cam.project(pts))
    to_points = pts - cam.centre
    to_points /= np.linalg.norm(to_points, axis=1, keepdims=True)
    np.testing.assert_allclose(d, to_points, atol=1e-12)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"R": np.diag([1.0, 1.0, -1.0])}, "rotation"),
        ({"R": np.eye(3) * 1.1}, "rotation"),
        ({"f": 0.0}, "positive focal"),
        ({"f": float("nan")}, "finite"),
        ({"t": np.array([0.0, np.inf, 1.0])}, "finite"),
        ({"width": 0}, "positive sizes"),
        ({"t": np.zeros(2)}, "3 numbers"),
    ],
)
def test_invalid_cameras_are_refused(change: dict[str, object], message: str) -> None:
    with pytest.raises(CameraError, match=message):
        make_camera().replace(**change)


def test_camera_json_round_trip(tmp_path) -> None:
    cams = {"left": make_camera(-20), "right": make_camera(20, f=2000.0)}
    pts = {1225: np.array([1.0, -3.2, 9.9]), 0: np.array([0.0, 0.0, 12.0])}
    path = tmp_path / "cameras.json"
    save_cameras(path, CameraSet(cameras=cams, points=pts, rms_px=0.7))
    loaded = load_cameras(path)
    assert loaded.rms_px == 0.7
    assert set(loaded.cameras) == {"left", "right"}
    for name, cam in cams.items():
        np.testing.assert_allclose(loaded.cameras[name].R, cam.R)
        np.testing.assert_allclose(loaded.cameras[name].t, cam.t)
        assert loaded.cameras[name].f == cam.f
    np.testing.assert_allclose(loaded.points[1225], pts[1225])
    doc = json.loads(path.read_text())
    assert doc["format"] == "facesynth/cameras@1"
    assert list(doc["points"]) == ["1225", "0"]


def test_camera_file_refuses_unknown_versions_and_bad_entries(tmp_path) -> None:
    path = tmp_path / "c.json"
    path.write_text(json.dumps({"format": "facesynth/cameras@2", "cameras": {}}))
    with pytest.raises(FormatError, match="unsupported version"):
        load_cameras(path)
    path.write_text(json.dumps({"format": "facesynth/cameras@1", "cameras": {"a": {"width": 10}}}))
    with pytest.raises(FormatError, match="missing field 'height'"):
        load_cameras(path)
    path.write_text("{not json")
    with pytest.raises(FormatError, match="not valid JSON"):
        load_cameras(path)


def test_paper_params_refuse_non_positive_scale() -> None:
    with pytest.raises(CameraError, match="positive"):
        Camera.from_paper(PaperParams(np.eye(3), 0.0, 0.0, -0.1, 10.0), 0.0, 0.0, 10, 10)
