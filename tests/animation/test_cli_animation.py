"""`facesynth demo-subject`, `blend` and `animate` end to end."""

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from facesynth.cli import main
from facesynth.images import load_image

pytestmark = pytest.mark.slow
ARTIFACTS = Path(__file__).resolve().parents[2] / "artifacts"


@pytest.fixture(scope="module")
def subject_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("subject")
    assert main(["demo-subject", "-o", str(folder), "--texture-size", "256"]) == 0
    return folder


def test_demo_subject_and_blend(
    subject_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    doc = json.loads((subject_dir / "subject.json").read_text())
    expressions = doc["expressions"]
    assert list(expressions) == [
        "neutral",
        "happy",
        "amused",
        "angry",
        "surprised",
        "sad",
        "sleepy",
        "pained",
    ]
    # Every expression shares one skin: the files are written once.
    files = {f for e in expressions.values() for f in e["textures"].values()}
    assert len(files) == len(expressions["neutral"]["textures"])
    out = tmp_path / "worried.png"
    args = ["blend", "--subject", str(subject_dir), "-o", str(out)]
    assert main([*args, "--weights", "surprised=0.5,sad=0.5", "--size", "128"]) == 0
    image = load_image(out)
    assert image.shape == (128, 128, 3)
    assert image.std() > 0.1
    assert main([*args, "--weights", "joyful=1"]) == 1
    assert main([*args, "--weights", "happy"]) == 1
    # With the neutral named the weights must sum to 1; without it, it takes the rest, and a
    # negative rest (an exaggerated blend) is said.
    capsys.readouterr()
    assert main([*args, "--weights", "neutral=0.5,happy=0.9", "--size", "64"]) == 1
    assert "sum to 1.4" in capsys.readouterr().err
    assert main([*args, "--weights", "happy=1.4", "--size", "64"]) == 0
    assert "exaggerated" in capsys.readouterr().err


def test_animate_to_gif_frames_and_mp4(subject_dir: Path, tmp_path: Path) -> None:
    blend = [
        {"time": 0, "value": {}},
        {"time": 0.5, "value": {"happy": 1}, "easing": [0.42, 0, 0.58, 1]},
        {"time": 1.0, "value": {"surprised": 1}},
    ]
    gaze = [{"time": 0, "value": [0, 0]}, {"time": 1, "value": [20, 5]}]
    pose = [
        {"time": 0, "value": {"rotation_deg": [0, 0, 0]}},
        {"time": 1, "value": {"rotation_deg": [15, 0, 0]}},
    ]
    tracks = {"blend": blend, "gaze": gaze, "pose": pose}
    timeline = {"format": "facesynth/timeline@1", "duration": 1.0, "fps": 6, "tracks": tracks}
    tl = tmp_path / "timeline.json"
    tl.write_text(json.dumps(timeline))
    gif = tmp_path / "a.gif"
    run = ["animate", str(tl), "--subject", str(subject_dir), "--size", "96"]
    assert main([*run, "-o", str(gif)]) == 0
    with Image.open(gif) as im:
        assert im.n_frames == 7
    frames = tmp_path / "frames"
    assert (
        main(
            [
                "animate",
                str(tl),
                "--subject",
                str(subject_dir),
                "-o",
                str(frames),
                "--size",
                "96",
                "--fps",
                "4",
            ]
        )
        == 0
    )
    pngs = sorted(frames.glob("frame_*.png"))
    assert len(pngs) == 5
    first, last = load_image(pngs[0]), load_image(pngs[-1])
    assert np.abs(first - last).max() > 0.2  # the face changed over the animation
    # A contact sheet for a person to look at.
    ARTIFACTS.mkdir(exist_ok=True)
    sheet = Image.new("RGB", (96 * len(pngs), 96))
    for k, p in enumerate(pngs):
        sheet.paste(Image.open(p), (96 * k, 0))
    sheet.save(ARTIFACTS / "animation_contact_sheet.png")
    mp4 = tmp_path / "a.mp4"
    assert main([*run, "-o", str(mp4)]) == 0
    assert mp4.stat().st_size > 1000
    import imageio_ffmpeg

    frames_in_video, _ = imageio_ffmpeg.count_frames_and_secs(str(mp4))
    assert frames_in_video == 7
