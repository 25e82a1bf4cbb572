"""A take tracked in ranges of frames on Dask, each range warmed up on the frames before it,
joins into what one sequential run tracks (issue 17)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from facesynth.batch import connect
from facesynth.batch.track import count_frames, track_in_chunks
from facesynth.cli.app import main
from facesynth.errors import InputError
from facesynth.expression import synthetic_subject
from facesynth.expression.io import save_subject
from facesynth.paths import data_root
from facesynth.project import init_project
from facesynth.project.rig import rig_project
from facesynth.project.track import read_frames, track_frames
from facesynth.rig import read_live_link_csv
from facesynth.rotation import rotation_angle_deg
from facesynth.template import Template

VIDEO = data_root() / "data" / "nersemble-074-video"
# Ranges of 8 frames, each warmed up on the 10 before it, against one run: the warm-up forgets
# the range's different start by about 0.6 a frame (measured: 3 frames leave 0.048 of a
# weight, 6 leave 0.007). The first range is the sequential run's exactly.
CHUNK, WARMUP = 8, 10
WEIGHT_TOL = 0.003
HEAD_TOL_DEG = 0.01


@pytest.fixture(scope="module")
def rigged(template: Template, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A synthetic person's project with its rig (the actor of the video drives it)."""
    root = tmp_path_factory.mktemp("rigged") / "p"
    init_project(root, subject="s")
    save_subject(root / "subject", synthetic_subject(4, template=template), template)
    rig_project(root)
    return root


@pytest.mark.slow
def test_ranges_join_into_the_sequential_take(rigged: Path, tmp_path: Path) -> None:
    views = [sorted(VIDEO.glob(f"{v}_f*.png")) for v in ("view1", "view2")]
    assert count_frames(views[0]) == 23
    sequential = track_frames(rigged, [read_frames(v)[0] for v in views], fps=10.0)
    with connect(workers=2) as client:
        chunked = track_in_chunks(client, rigged, views, fps=10.0, chunk_frames=CHUNK, warmup_frames=WARMUP)
        with pytest.raises(InputError, match="different numbers of frames"):
            track_in_chunks(client, rigged, [views[0], views[1][:-1]], fps=10.0)
        with pytest.raises(InputError, match="calibrate_frame"):
            track_in_chunks(client, rigged, views, fps=10.0, calibrate_frame=23)
    np.testing.assert_array_equal(chunked.weights[:CHUNK], sequential.weights[:CHUNK])
    np.testing.assert_allclose(chunked.weights, sequential.weights, atol=WEIGHT_TOL, rtol=0)
    np.testing.assert_allclose(chunked.take.weights, sequential.take.weights, atol=WEIGHT_TOL, rtol=0)
    turns = [rotation_angle_deg(a, b) for a, b in zip(chunked.head_R, sequential.head_R, strict=True)]
    assert max(turns) < HEAD_TOL_DEG
    np.testing.assert_allclose(chunked.rms_px, sequential.rms_px, atol=0.01)
    assert chunked.lost == sequential.lost
    np.testing.assert_allclose(chunked.take.times_s, sequential.take.times_s)
    # The command: the same ranges from the command line, a Live Link take written.
    take = tmp_path / "take.csv"
    args = ["track", str(rigged), *map(str, views[0]), "--view", *map(str, views[1]), "-o", str(take)]
    assert (
        main(
            [
                *args,
                "--fps",
                "10",
                "--workers",
                "2",
                "--chunk-frames",
                str(CHUNK),
                "--warmup-frames",
                str(WARMUP),
            ]
        )
        == 0
    )
    np.testing.assert_allclose(read_live_link_csv(take).weights, chunked.take.weights, atol=1e-9)
