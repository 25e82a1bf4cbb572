import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from facesynth.animation import EASE_IN_OUT, LINEAR, Bezier, Keyframe, Timeline, load_timeline, save_timeline
from facesynth.errors import FormatError, InputError
from facesynth.expression import synthetic_subject, weight_column

controls = st.tuples(st.floats(0, 1), st.floats(-0.5, 1.5), st.floats(0, 1), st.floats(-0.5, 1.5))


@settings(max_examples=50)
@given(c=controls)
def test_bezier_timing_hits_its_ends_and_time_runs_forward(c) -> None:
    b = Bezier(*c)
    assert b(0.0) == pytest.approx(0.0, abs=1e-9)
    assert b(1.0) == pytest.approx(1.0, abs=1e-9)
    u = np.linspace(0, 1, 201)
    # Time is the curve's x coordinate, increasing along it: every time has one progress value.
    x = b._coord(np.linspace(0, 1, 2001), b.x1, b.x2)
    assert np.all(np.diff(x) >= -1e-12)
    if 0 <= c[1] <= 1 and 0 <= c[3] <= 1:
        assert np.all(np.diff(b(u)) >= -1e-9)  # no overshoot: monotonic progress


def test_bezier_rejects_time_running_backwards() -> None:
    with pytest.raises(InputError, match="time runs forward"):
        Bezier(1.2, 0.0, 0.5, 1.0)


def timeline() -> Timeline:
    return Timeline(
        duration=4.0,
        tracks={
            "blend": [
                Keyframe(0.0, {"neutral": 1.0}),
                Keyframe(1.0, {"happy": 1.0}, EASE_IN_OUT),
                Keyframe(3.0, {"surprised": 0.5, "sad": 0.5}),
            ],
            "gaze": [Keyframe(0.0, [0.0, 0.0]), Keyframe(2.0, [15.0, 5.0])],
            "pose": [Keyframe(0.0, {"rotation_deg": [0, 0, 0], "translation": [0, 0, 0]}),
                     Keyframe(4.0, {"rotation_deg": [0, 20, 0], "translation": [1, 0, 0]})],
        },
    )  # fmt: skip


def test_sampling_hits_keyframes_and_holds_outside() -> None:
    tl = timeline()
    assert tl.sample(1.0).weights["happy"] == pytest.approx(1.0)
    last = tl.sample(3.0).weights
    assert last.get("happy", 0.0) == pytest.approx(0.0)
    assert last["surprised"] == pytest.approx(0.5)
    assert last["sad"] == pytest.approx(0.5)
    assert tl.sample(3.9).weights == tl.sample(3.0).weights
    mid = tl.sample(0.5)
    assert 0.0 < mid.weights["happy"] < 1.0
    assert mid.weights["happy"] == pytest.approx(EASE_IN_OUT(0.5))
    np.testing.assert_allclose(tl.sample(2.0).gaze_deg, [15, 5])
    np.testing.assert_allclose(tl.sample(2.0).rotation_deg, [0, 10, 0])
    assert len(tl.frame_times(30)) == 121
    assert len(tl.frame_times(24)) == 97


def test_json_round_trip(tmp_path) -> None:
    path = tmp_path / "t.json"
    save_timeline(path, timeline())
    again = load_timeline(path)
    for t in np.linspace(0, 4, 17):
        a, b = timeline().sample(t), again.sample(t)
        assert a.weights == pytest.approx(b.weights)
        np.testing.assert_allclose(a.gaze_deg, b.gaze_deg)
    doc = json.loads(path.read_text())
    doc["tracks"]["blend"][1]["time"] = 5.0
    path.write_text(json.dumps(doc))
    with pytest.raises(InputError, match=r"must lie in \[0, 4.0\]"):
        load_timeline(path)
    doc["format"] = "facesynth/timeline@7"
    path.write_text(json.dumps(doc))
    with pytest.raises(FormatError, match="unsupported version"):
        load_timeline(path)


@pytest.mark.parametrize(
    ("tracks", "message"),
    [
        ({"blend": [Keyframe(1.0, {"happy": 1}), Keyframe(0.5, {"sad": 1})]}, "increase strictly"),
        ({"face": []}, "unknown track"),
        ({"gaze": [Keyframe(0.0, [1.0])]}, "yaw_deg, pitch_deg"),
        ({"blend": [Keyframe(0.0, {"happy": float("nan")})]}, "finite weights"),
        ({"rig": [Keyframe(0.0, {"jawOpen": float("inf")})]}, "finite weights"),
        ({"rig": [Keyframe(0.0, {"jaw_open": 0.5})]}, "not ARKit shape names"),
        ({"rig": [Keyframe(0.0, {"jawOpen": 1})], "blend": [Keyframe(0.0, {"happy": 1})]}, "not both"),
    ],
)
def test_validation(tracks, message) -> None:
    with pytest.raises(InputError, match=message):
        Timeline(duration=2.0, tracks=tracks)


def test_one_timeline_retargets_to_two_subjects_with_the_same_weights() -> None:
    tl = timeline()
    a, b = synthetic_subject(1), synthetic_subject(2)
    for subject in (a, b):
        subject.require(tl.expression_names())
    for t in tl.frame_times(10):
        state = tl.sample(t)
        np.testing.assert_array_equal(weight_column(a, state.weights), weight_column(b, state.weights))
    missing = synthetic_subject(3)
    lacking = type(missing)("lacking", {n: e for n, e in missing.expressions.items() if n != "sad"})
    with pytest.raises(InputError, match=r"lacks the expression\(s\) \['sad'\]"):
        lacking.require(tl.expression_names())


def test_linear_is_the_identity() -> None:
    u = np.linspace(0, 1, 11)
    np.testing.assert_allclose(LINEAR(u), u, atol=1e-12)


def test_camera_keyframes_move_the_view() -> None:
    tl = Timeline(
        duration=2.0,
        tracks={
            "camera": [
                Keyframe(0.0, {"azimuth_deg": -30.0}),
                Keyframe(2.0, {"azimuth_deg": 30.0, "distance": 80.0}),
            ]
        },
    )
    np.testing.assert_allclose(tl.sample(1.0).camera, [0.0, 5.0, 70.0, 1200.0], atol=1e-9)
    assert tl.sample(0.0).camera is not None
    assert Timeline(1.0).sample(0.5).camera is None
    with pytest.raises(InputError, match="camera value has fields"):
        Timeline(1.0, {"camera": [Keyframe(0.0, {"zoom": 2.0})]})
    with pytest.raises(InputError, match="must be positive"):
        Timeline(1.0, {"camera": [Keyframe(0.0, {"distance": -1.0})]})


def test_a_rig_track_samples_and_round_trips_by_arkit_names(tmp_path) -> None:
    tl = Timeline(
        duration=2.0,
        tracks={
            "rig": [Keyframe(0.0, {"jawOpen": 0.2}), Keyframe(2.0, {"jawOpen": 1.0, "eyeBlinkLeft": 0.5})]
        },
    )
    state = tl.sample(1.0)
    assert state.weights == {}
    assert state.rig_weights == pytest.approx({"jawOpen": 0.6, "eyeBlinkLeft": 0.25})
    path = tmp_path / "take.json"
    save_timeline(path, tl)
    assert load_timeline(path).sample(1.5).rig_weights == pytest.approx(tl.sample(1.5).rig_weights)
