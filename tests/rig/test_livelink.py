"""Live Link Face CSV takes: read, write, round trip."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from facesynth.errors import FormatError, InputError
from facesynth.expression import gaze_rotation
from facesynth.rig import ARKIT_NAMES, Take, read_live_link_csv, write_live_link_csv
from facesynth.rig.livelink import LIVE_LINK_COLUMNS, ROTATION_COLUMNS

# Frame times come back within this (s): the timecode keeps a thousandth of a frame.
TIME_TOL_S = 1e-5


def test_a_take_written_reads_back_equal(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    n = 30
    take = Take(
        times_s=np.arange(n) / 60.0,
        weights=rng.uniform(0.0, 1.0, (n, 52)),
        rotations=rng.uniform(-0.5, 0.5, (n, 9)),
        fps=60.0,
        start_timecode="17:24:01:23.379",
    )
    path = tmp_path / "take.csv"
    write_live_link_csv(path, take)
    header = path.read_text().splitlines()[0].split(",")
    assert header[:3] == ["Timecode", "BlendShapeCount", "EyeBlinkLeft"]
    assert len(header) == 63
    assert header[-1] == "RightEyeRoll"
    back = read_live_link_csv(path, fps=60.0)
    np.testing.assert_array_equal(back.weights, take.weights)
    np.testing.assert_array_equal(back.rotations, take.rotations)
    np.testing.assert_allclose(back.times_s, take.times_s, atol=TIME_TOL_S)
    assert back.start_timecode == take.start_timecode
    assert back.frame(3)["jawOpen"] == take.weights[3, ARKIT_NAMES.index("jawOpen")]


def test_a_file_as_the_app_writes_it(tmp_path: Path) -> None:
    """Columns in the app's order; frames 1/60 s apart across a second's boundary."""
    rows = [",".join(LIVE_LINK_COLUMNS)]
    for code, jaw in (("10:00:00:58.500", 0.1), ("10:00:00:59.500", 0.2), ("10:00:01:00.500", 0.3)):
        values = ["0"] * 61
        values[LIVE_LINK_COLUMNS.index("JawOpen") - 2] = str(jaw)
        rows.append(",".join([code, "61", *values]))
    path = tmp_path / "app.csv"
    path.write_text("\n".join(rows) + "\n")
    take = read_live_link_csv(path)
    np.testing.assert_allclose(take.times_s, [0.0, 1 / 60, 2 / 60], atol=TIME_TOL_S)
    np.testing.assert_allclose(take.weights[:, ARKIT_NAMES.index("jawOpen")], [0.1, 0.2, 0.3])


def test_the_apps_rotation_signs_become_facesynths(tmp_path: Path) -> None:
    """Live Link Face records a gaze to the person's left and up as negative eye yaw and pitch
    (seen in the app's recordings): read, they are facesynth's positive yaw (toward the left)
    and pitch (up); written back, the app's signs again."""
    values = ["0"] * 61
    for name, v in (
        ("EyeLookOutLeft", 0.9), ("EyeLookInRight", 0.9), ("EyeLookUpLeft", 0.6), ("EyeLookUpRight", 0.6),
        ("LeftEyeYaw", -0.55), ("LeftEyePitch", -0.33), ("RightEyeYaw", -0.5), ("RightEyePitch", -0.33),
        ("HeadYaw", -0.2), ("HeadPitch", 0.1), ("HeadRoll", 0.05),
    ):  # fmt: skip
        values[LIVE_LINK_COLUMNS.index(name) - 2] = str(v)
    path = tmp_path / "gaze.csv"
    path.write_text(",".join(LIVE_LINK_COLUMNS) + "\n" + ",".join(["00:00:00:00.000", "61", *values]) + "\n")
    take = read_live_link_csv(path)
    rot = dict(zip(ROTATION_COLUMNS, take.rotations[0], strict=True))
    assert rot["LeftEyeYaw"] == pytest.approx(0.55)  # toward the person's left
    assert rot["RightEyeYaw"] == pytest.approx(0.5)
    assert rot["LeftEyePitch"] == pytest.approx(0.33)  # up
    assert rot["HeadYaw"] == pytest.approx(0.2)
    assert rot["HeadPitch"] == pytest.approx(-0.1)  # the head down
    # facesynth's gaze convention agrees: positive yaw and pitch turn the eye's forward axis
    # (+z) toward the person's left (+x) and up (+y).
    forward = gaze_rotation(np.degrees(rot["LeftEyeYaw"]), np.degrees(rot["LeftEyePitch"])) @ [0.0, 0.0, 1.0]
    assert forward[0] > 0.4
    assert forward[1] > 0.2
    again = tmp_path / "again.csv"
    write_live_link_csv(again, take)
    row = again.read_text().splitlines()[1].split(",")
    assert float(row[LIVE_LINK_COLUMNS.index("LeftEyeYaw")]) == pytest.approx(-0.55)
    assert float(row[LIVE_LINK_COLUMNS.index("HeadRoll")]) == pytest.approx(0.05)


def test_bad_files_and_takes_are_named(tmp_path: Path) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text("Timecode,JawOpen\n00:00:00:00.000,0.5\n")
    with pytest.raises(FormatError, match="no column BlendShapeCount"):
        read_live_link_csv(bad)
    rows = [",".join(LIVE_LINK_COLUMNS), ",".join(["00:00:00:01.000", "61", *["x"] * 61])]
    bad.write_text("\n".join(rows))
    with pytest.raises(FormatError, match="line 2"):
        read_live_link_csv(bad)
    with pytest.raises(InputError, match="increasing"):
        Take(np.array([0.0, 0.0]), np.zeros((2, 52)), np.zeros((2, 9)))
    with pytest.raises(InputError, match="weights"):
        Take(np.array([0.0]), np.zeros((1, 51)), np.zeros((1, 9)))


def test_timecodes_across_a_second_and_just_under_one(tmp_path: Path) -> None:
    """A frame a hair before a second's end is written as the next second's frame 0, never as
    frame 60 of this one; a 30 frames-a-second take round-trips at 60's timecodes."""
    from facesynth.rig.livelink import _timecode

    assert _timecode(0.999995, 60.0) == "00:00:01:00.000"
    assert _timecode(1.0 - 1e-10, 60.0) == "00:00:01:00.000"
    assert _timecode(3661.5, 60.0) == "01:01:01:30.000"
    n = 75
    take = Take(np.arange(n) / 30.0, np.zeros((n, 52)), np.zeros((n, 9)), fps=60.0)
    path = tmp_path / "t.csv"
    write_live_link_csv(path, take)
    np.testing.assert_allclose(read_live_link_csv(path).times_s, take.times_s, atol=TIME_TOL_S)
    with pytest.raises(InputError, match="fps"):
        read_live_link_csv(path, fps=0.0)
    with pytest.raises(InputError, match="start_timecode"):
        Take(np.array([0.0]), np.zeros((1, 52)), np.zeros((1, 9)), start_timecode="00:99:70:75")
    text = path.read_text().splitlines()
    text[2] = text[2].rsplit(",", 1)[0] + ",nan"
    path.write_text("\n".join(text))
    with pytest.raises(FormatError, match="line 3"):
        read_live_link_csv(path)
