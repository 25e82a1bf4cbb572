"""A long timeline rendered in frame ranges on Dask joins into the single-process render, frame
for frame (issue 17)."""

from __future__ import annotations

from pathlib import Path

import pytest

from facesynth.animation import (
    Keyframe,
    Timeline,
    load_timeline,
    render_frames,
    save_timeline,
    write_animation,
)
from facesynth.batch import connect, render_in_chunks
from facesynth.batch.render import frame_file
from facesynth.cli.app import main
from facesynth.errors import InputError
from facesynth.expression import synthetic_subject
from facesynth.expression.io import load_subject, save_subject
from facesynth.template import Template

FRAMES = 2000
SIZE = 48  # small frames: the test is about ranges joining, not pixels


@pytest.fixture(scope="module")
def scene(template: Template, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    base = tmp_path_factory.mktemp("scene")
    subject_dir = base / "subject"
    save_subject(
        subject_dir, synthetic_subject(1, template=template, textures=True, texture_size=64), template
    )
    fps = 30.0
    timeline = Timeline(
        duration=(FRAMES - 1) / fps,
        tracks={
            "blend": [
                Keyframe(0.0, {"neutral": 1.0}),
                Keyframe(20.0, {"happy": 1.0}),
                Keyframe(45.0, {"surprised": 0.6, "sad": 0.4}),
            ],
            "pose": [
                Keyframe(0.0, {"rotation_deg": [0.0, 0.0, 0.0], "translation": [0.0, 0.0, 0.0]}),
                Keyframe(60.0, {"rotation_deg": [25.0, 5.0, -3.0], "translation": [0.0, 0.0, 0.0]}),
            ],
            "gaze": [Keyframe(0.0, [0.0, 0.0]), Keyframe(30.0, [10.0, -5.0])],
        },
        fps=fps,
    )
    path = base / "long.json"
    save_timeline(path, timeline)
    return path, subject_dir


@pytest.mark.slow
def test_a_long_timeline_in_ranges_is_the_single_render_frame_for_frame(
    scene: tuple[Path, Path], template: Template, tmp_path: Path
) -> None:
    timeline_file, subject_dir = scene
    timeline = load_timeline(timeline_file)
    assert len(timeline.frame_times()) == FRAMES
    single = tmp_path / "single"
    frames = render_frames(timeline, load_subject(subject_dir), template, size=SIZE)
    assert write_animation(single, frames, timeline.fps) == FRAMES
    chunked = tmp_path / "chunked"
    seen: list[int] = []
    with connect(workers=2) as client:
        count = render_in_chunks(
            client, timeline_file, subject_dir, chunked, size=SIZE, chunk_frames=300,
            progress=lambda done, total: seen.append(done),
        )  # fmt: skip
        assert count == FRAMES
        assert seen[-1] == FRAMES
        assert len(seen) == 7  # ranges of 300, the last of 200
        for k in range(FRAMES):
            assert frame_file(chunked, k).read_bytes() == frame_file(single, k).read_bytes(), k
        # A video joins the ranges in order: the same frames as one process's video.
        short = tmp_path / "short.json"
        save_timeline(
            short, Timeline(duration=2.0, tracks={"blend": list(timeline.tracks["blend"])[:1]}, fps=15.0)
        )
        one = tmp_path / "one.mp4"
        assert (
            main(["animate", str(short), "--subject", str(subject_dir), "-o", str(one), "--size", "64"]) == 0
        )
        two = tmp_path / "two.mp4"
        assert render_in_chunks(client, short, subject_dir, two, size=64, chunk_frames=7) == 31
        assert not (tmp_path / ".two.mp4.frames").exists()
        assert two.read_bytes() == one.read_bytes()  # the same frames, encoded the same way
        three = tmp_path / "three.mp4"
        command = ["animate", str(short), "--subject", str(subject_dir), "-o", str(three), "--size", "64"]
        assert main([*command, "--workers", "2", "--chunk-frames", "10"]) == 0
        assert three.read_bytes() == one.read_bytes()
        with pytest.raises(InputError, match="chunk_frames"):
            render_in_chunks(client, short, subject_dir, two, chunk_frames=0)


def test_a_frame_range_outside_the_timeline_is_refused(scene: tuple[Path, Path], template: Template) -> None:
    timeline_file, subject_dir = scene
    timeline = load_timeline(timeline_file)
    subject = load_subject(subject_dir)
    with pytest.raises(InputError, match="frames"):
        next(render_frames(timeline, subject, template, size=SIZE, frames=range(0, FRAMES + 1)))
    with pytest.raises(InputError, match="frames"):
        next(render_frames(timeline, subject, template, size=SIZE, frames=range(0, 10, 2)))
    last = list(render_frames(timeline, subject, template, size=SIZE, frames=range(FRAMES - 1, FRAMES)))
    assert len(last) == 1
