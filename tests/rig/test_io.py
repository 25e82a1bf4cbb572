"""Rigs on disk (facesynth/rig@1)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from facesynth.errors import FormatError
from facesynth.rig import PersonalRig, load_rig, save_rig
from facesynth.rig.io import RIG_ARRAYS_STEM


def test_a_rig_saved_loads_back(tmp_path: Path, transferred: PersonalRig) -> None:
    rig = PersonalRig(
        transferred.names,
        transferred.neutral,
        transferred.deltas,
        transferred.eyes,
        {"smile": {"mouthSmile_L": 0.5}},
    )
    save_rig(tmp_path, rig, {"note": "test"})
    back = load_rig(tmp_path)
    assert back.names == rig.names
    np.testing.assert_array_equal(back.neutral, rig.neutral)
    np.testing.assert_allclose(back.deltas, rig.deltas, atol=1e-6)
    np.testing.assert_array_equal(back.eyes["eye_left"], rig.eyes["eye_left"])
    assert back.captured == {"smile": {"mouthSmile_L": 0.5}}
    w = {"jawOpen": 0.7, "eyeLookUp_R": 0.4}
    np.testing.assert_allclose(back.vertices(w), rig.vertices(w), atol=1e-5)


def test_arrays_that_are_not_the_rigs_are_refused(tmp_path: Path, transferred: PersonalRig) -> None:
    save_rig(tmp_path, transferred)
    (arrays,) = tmp_path.glob(f"{RIG_ARRAYS_STEM}_*.npz")
    arrays.write_bytes(b"not the arrays")
    with pytest.raises(FormatError, match="not the file this rig was written with"):
        load_rig(tmp_path)
    with pytest.raises(FormatError, match="no such file"):
        load_rig(tmp_path / "nowhere")


def test_saving_again_replaces_the_arrays_and_keeps_the_gaze_angles(
    tmp_path: Path, transferred: PersonalRig
) -> None:
    """A second save leaves one arrays file (the new one); the gaze shapes' angles come back."""
    from dataclasses import replace

    save_rig(tmp_path, transferred)
    wide = replace(transferred, eye_look_deg={"Out": 40.0, "In": 35.0, "Up": 20.0, "Down": 30.0})
    save_rig(tmp_path, wide)
    assert len(list(tmp_path.glob(f"{RIG_ARRAYS_STEM}_*.npz"))) == 1
    back = load_rig(tmp_path)
    assert back.eye_look_deg == wide.eye_look_deg
    assert back.gaze_deg({"eyeLookOut_L": 1.0})["eye_left"] == (40.0, 0.0)
