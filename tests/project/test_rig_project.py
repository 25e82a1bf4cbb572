"""``facesynth rig``: the person's rig from a project's subject, into its rig folder."""

from __future__ import annotations

import functools
import json
from pathlib import Path

import numpy as np
import pytest

from facesynth.cli import main
from facesynth.errors import ProjectError
from facesynth.expression import synthetic_subject
from facesynth.expression.io import save_subject
from facesynth.images import load_image
from facesynth.landmarks import detect_landmarks
from facesynth.landmarks.evaluate import mouth_opening
from facesynth.paths import data_root
from facesynth.project import init_project
from facesynth.project.rig import rig_project
from facesynth.rig import ARKIT_NAMES, load_rig, read_live_link_csv
from facesynth.template import Template

# The figure: jawOpen follows the mouth's opening with a correlation of 0.9 or more.
MIN_JAW_CORRELATION = 0.9


@pytest.fixture
def project(tmp_path: Path, template: Template) -> Path:
    root = tmp_path / "p"
    init_project(root, subject="s")
    save_subject(
        root / "subject", synthetic_subject(4, template=template, textures=True, texture_size=64), template
    )
    return root


def test_the_command_writes_a_rig_that_reproduces_the_captured_expressions(
    project: Path, template: Template, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["rig", str(project), "--assign", "tongueOut=happy", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["format"] == "facesynth/rig-report@1"
    assert doc["shapes"] == 54
    assert doc["assigned"] == {"tongueOut": "happy"}
    for name, before in doc["error_before_mm"].items():
        assert doc["error_after_mm"][name] <= before, name
    rig = load_rig(project / "rig")
    assert "tongueOut" in rig.names
    saved = json.loads((project / "rig" / "rig.json").read_text())
    assert saved["arkit"]["eyeBlink_L"] == "eyeBlinkLeft"
    assert saved["arkit"]["tongueOut"] == "tongueOut"
    # The surprised expression's weights reproduce its face from the saved rig (within 0.1 mm).
    face = template.region("narrow_face")
    want = synthetic_subject(4, template=template).expressions["surprised"].vertices
    got = rig.blend(rig.captured["surprised"])
    assert np.linalg.norm((got - want)[face], axis=1).mean() < 0.01


def test_without_a_subject_or_with_a_bad_assignment_it_says_so(project: Path, tmp_path: Path) -> None:
    bare = tmp_path / "bare"
    init_project(bare, subject="b")
    with pytest.raises(ProjectError, match="no subject built yet"):
        rig_project(bare)
    assert main(["rig", str(project), "--assign", "tongueOut"]) == 1
    assert main(["rig", str(project), "--assign", "jawOpen=happy"]) == 1
    assert main(["rig", str(project), "--assign", "tongueOut=nope"]) == 1


def test_the_export_carries_the_rig_unless_told_not_to(
    project: Path, tmp_path: Path, template: Template, capsys: pytest.CaptureFixture[str]
) -> None:
    from facesynth.rig import ARKIT_NAMES

    assert main(["rig", str(project), "--json"]) == 0
    capsys.readouterr()
    assert main(["export", str(project), "-o", str(tmp_path / "a.glb"), "--json"]) == 0
    targets = json.loads(capsys.readouterr().out)["morph_targets"]
    assert targets[-52:] == list(ARKIT_NAMES)
    assert main(["export", str(project), "-o", str(tmp_path / "b.glb"), "--no-rig", "--json"]) == 0
    assert not set(ARKIT_NAMES) & set(json.loads(capsys.readouterr().out)["morph_targets"])
    # A rig made from an earlier neutral is not exported with the new one: left out, said so.
    subject = synthetic_subject(5, template=template)
    save_subject(project / "subject", subject, template)
    assert main(["export", str(project), "-o", str(tmp_path / "c.glb"), "--json"]) == 0
    out = capsys.readouterr()
    assert "earlier build of the neutral" in out.err
    assert not set(ARKIT_NAMES) & set(json.loads(out.out)["morph_targets"])


def test_a_live_link_take_plays_on_the_exported_rig(
    project: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A Live Link Face take exported as the GLB's animation: its jawOpen column is the
    jawOpen morph target's weight frame by frame."""
    import pygltflib

    from facesynth.rig import ARKIT_NAMES, Take, write_live_link_csv

    n = 12
    weights = np.zeros((n, 52))
    weights[:, ARKIT_NAMES.index("jawOpen")] = np.linspace(0.0, 1.0, n)
    rotations = np.zeros((n, 9))
    rotations[:, 0] = np.radians(np.linspace(0.0, 30.0, n))  # the head turns 30 degrees
    take_file = tmp_path / "take.csv"
    write_live_link_csv(take_file, Take(np.arange(n) / 60.0, weights, rotations))
    assert main(["export", str(project), "-o", str(tmp_path / "t.glb"), "--take", str(take_file)]) == 1
    assert "no rig to play it" in capsys.readouterr().err
    assert main(["rig", str(project), "--json"]) == 0
    capsys.readouterr()
    out = tmp_path / "t.glb"
    assert main(["export", str(project), "-o", str(out), "--take", str(take_file), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["animation_frames"] == n
    gltf = pygltflib.GLTF2().load_binary(str(out))
    blob = gltf.binary_blob()
    sampler = gltf.animations[0].samplers[0]
    acc = gltf.accessors[sampler.output]
    view = gltf.bufferViews[acc.bufferView]
    w = np.frombuffer(blob, np.float32, acc.count, view.byteOffset + (acc.byteOffset or 0))
    names = gltf.meshes[0].extras["targetNames"]
    w = w.reshape(n, len(names))
    np.testing.assert_allclose(w[:, names.index("jawOpen")], np.linspace(0.0, 1.0, n), atol=1e-6)
    # The head joint turns with the take's yaw: about +y, 30 degrees at the end.
    head = next(i for i, node in enumerate(gltf.nodes) if node.name == "head")
    (channel,) = [
        c for c in gltf.animations[0].channels if c.target.node == head and c.target.path == "rotation"
    ]
    acc = gltf.accessors[gltf.animations[0].samplers[channel.sampler].output]
    view = gltf.bufferViews[acc.bufferView]
    q = np.frombuffer(blob, np.float32, acc.count * 4, view.byteOffset + (acc.byteOffset or 0)).reshape(-1, 4)
    x, y, z, qw = q[-1]
    assert abs(x) < 1e-4
    assert abs(z) < 1e-4
    assert np.degrees(2 * np.arctan2(y, qw)) == pytest.approx(30.0, abs=0.1)
    assert main(["export", str(project), "-o", str(tmp_path / "t.usda"), "--take", str(take_file)]) == 1


def test_a_real_video_drives_the_rig(
    project: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """nersemble-074's view from below (neutral, then a shout, then a laugh) tracked on the
    synthetic person's rig (another person: the first frame calibrates the neutral): jawOpen
    follows the mouth's opening measured from the frames' pixels (correlation >= 0.9, the
    issue's figure), and the take plays on the exported GLB."""
    frames = sorted((data_root() / "data" / "nersemble-074-video").glob("view1_f*.png"))
    assert len(frames) >= 20
    out = tmp_path / "take.csv"
    assert main(["track", str(project), *map(str, frames), "-o", str(out)]) == 1  # no rig yet
    assert "no rig yet" in capsys.readouterr().err
    assert main(["rig", str(project), "--json"]) == 0
    capsys.readouterr()
    assert main(["track", str(project), *map(str, frames), "-o", str(out), "--fps", "10", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["frames"] == len(frames)
    assert doc["lost_frames"] == []
    take = read_live_link_csv(out)  # at Live Link Face's 60, as export --take reads it
    np.testing.assert_allclose(take.times_s, np.arange(len(frames)) / 10.0, atol=1e-5)
    jaw = take.weights[:, ARKIT_NAMES.index("jawOpen")]
    assert np.corrcoef(jaw, _measured_opening())[0, 1] >= MIN_JAW_CORRELATION
    assert main(["export", str(project), "-o", str(tmp_path / "take.glb"), "--take", str(out)]) == 0
    capsys.readouterr()
    # Calibrated on a later frame (the last, the laugh settled): the frames before it wait and
    # are solved in order; a negative frame is refused before any is read.
    late = tmp_path / "late.csv"
    assert main(["track", str(project), *map(str, frames), "-o", str(late), "--calibrate", "22"]) == 0
    assert len(read_live_link_csv(late).times_s) == len(frames)
    assert main(["track", str(project), *map(str, frames), "-o", str(late), "--calibrate", "-1"]) == 1
    assert "calibrate_frame" in capsys.readouterr().err
    # The near-profile view, where the detector reads the shout's first frames as a closed
    # mouth: the photometric refinement follows the mouth all the same.
    profile = sorted((data_root() / "data" / "nersemble-074-video").glob("view0_f*.png"))
    photo = tmp_path / "photo.csv"
    assert main(["track", str(project), *map(str, profile), "-o", str(photo), "--photometric"]) == 0
    jaw = read_live_link_csv(photo).weights[:, ARKIT_NAMES.index("jawOpen")]
    assert np.corrcoef(jaw, _measured_opening())[0, 1] >= MIN_JAW_CORRELATION
    capsys.readouterr()
    # The same take from two of its synchronised views, solved together.
    other = sorted((data_root() / "data" / "nersemble-074-video").glob("view2_f*.png"))
    both = tmp_path / "both.csv"
    argv = ["track", str(project), *map(str, frames), "--view", *map(str, other), "-o", str(both), "--json"]
    shown = tmp_path / "side"
    assert main([*argv, "--side-by-side", str(shown)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["views"] == 2
    # One PNG a frame: each view's frame beside the person's rig drawn from that view's camera.
    pictures = sorted(shown.glob("frame_*.png"))
    assert len(pictures) == len(frames)
    h, w = np.asarray(load_image(frames[0])).shape[:2]
    first = np.asarray(load_image(pictures[0]))
    assert first.shape[:2] == (2 * h, 2 * w)
    drawn = first[:h, w:]
    assert np.mean(np.abs(drawn - 0.15) > 0.05) > 0.1  # the face is drawn, not only the background
    assert all(px is not None and px < 10.0 for px in doc["view_rms_px_median"])
    assert main([*argv[:-3], "--view", *map(str, other[:-1]), "-o", str(both)]) == 1  # a view ends early
    assert "ends at frame" in capsys.readouterr().err
    # The take as a timeline: animate draws the person's rig with it, export plays it on the GLB.
    timeline = tmp_path / "take.json"
    assert main(["track", str(project), *map(str, frames), "--fps", "10", "-o", str(timeline)]) == 0
    gif = tmp_path / "take.gif"
    subject_dir = str(project / "subject")
    assert main(["animate", str(timeline), "--subject", subject_dir, "-o", str(gif), "--size", "64"]) == 0
    assert "23 frames at 10 fps" in capsys.readouterr().out
    glb = tmp_path / "timeline.glb"
    assert main(["export", str(project), "-o", str(glb), "--timeline", str(timeline), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["animation_frames"] == len(frames)
    no_rig = tmp_path / "no-rig"
    assert (
        main(["animate", str(timeline), "--subject", subject_dir, "--rig", str(no_rig), "-o", str(gif)]) == 1
    )
    assert "holds no rig" in capsys.readouterr().err


@functools.cache
def _measured_opening() -> np.ndarray:
    """nersemble-074's mouth opening per frame, from the frames' pixels (not the detector's
    lips), the mean over its three views (which agree on it, r 0.88-0.97)."""
    video = data_root() / "data" / "nersemble-074-video"
    per_view = []
    for v in range(3):
        out = []
        for f in sorted(video.glob(f"view{v}_f*.png")):
            image = np.asarray(load_image(f))
            out.append(mouth_opening(image, detect_landmarks(image, model="mediapipe").points))
        per_view.append(out)
    return np.mean(per_view, axis=0)


def test_three_views_with_the_cameras_of_a_build(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The actor's own project (their relaxed face, the first frame's three views, built as
    photographs), rigged, then the three videos tracked together with the build's cameras
    (``--cameras``): jawOpen follows the mouth's opening (the issue's 0.9); with the focal
    length guessed (the frame's longer side, 358 px against the build's 919) it does not."""
    video = data_root() / "data" / "nersemble-074-video"
    views = [sorted(video.glob(f"view{v}_f*.png")) for v in range(3)]
    root = tmp_path / "actor"
    assert main(["init", str(root), "--name", "n074"]) == 0
    assert main(["add", str(root), "--expression", "neutral", *(str(v[0]) for v in views)]) == 0
    assert main(["build", str(root)]) == 0
    assert main(["rig", str(root)]) == 0
    capsys.readouterr()
    cameras = root / "expressions" / "neutral" / "cameras.json"
    opening = _measured_opening()
    got = {}
    for label, extra in (("build", ["--cameras", str(cameras)]), ("guess", [])):
        out = tmp_path / f"{label}.csv"
        argv = ["track", str(root), *map(str, views[0])]
        for v in views[1:]:
            argv += ["--view", *map(str, v)]
        assert main([*argv, "-o", str(out), "--fps", "10", "--json", *extra]) == 0
        doc = json.loads(capsys.readouterr().out)
        assert doc["views"] == 3
        assert all(px < 6.0 for px in doc["view_rms_px_median"])
        jaw = read_live_link_csv(out).weights[:, ARKIT_NAMES.index("jawOpen")]
        got[label] = float(np.corrcoef(jaw, opening)[0, 1])
    assert got["build"] >= MIN_JAW_CORRELATION, got
    assert got["guess"] < got["build"], got
    argv = [
        "track",
        str(root),
        *map(str, views[0]),
        "--view",
        *map(str, views[1]),
        "-o",
        str(tmp_path / "x.csv"),
    ]
    assert main([*argv, "--cameras", str(cameras)]) == 1  # three cameras for two views
    assert "one Camera per view" in capsys.readouterr().err


def test_head_angles_invert_the_head_pose_convention() -> None:
    from facesynth.expression import head_pose_rotation
    from facesynth.project.track import head_angles

    for angles in ((20.0, 10.0, 5.0), (-35.0, -20.0, 15.0), (80.0, 40.0, -30.0)):
        got = np.degrees(head_angles(head_pose_rotation(angles)))
        np.testing.assert_allclose(got, angles, atol=1e-9)
