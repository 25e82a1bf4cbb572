"""``facesynth build`` on the real UTwente photographs: outputs, rig accuracy, resuming, failures."""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from facesynth.annotations import load_annotations
from facesynth.camera_file import load_cameras
from facesynth.errors import ProjectError
from facesynth.expression.io import load_subject
from facesynth.fit import seat_mouth_inside, teeth_in_front
from facesynth.images import load_image, save_image
from facesynth.lens import Calibration, calibrate_checkerboard, save_calibration
from facesynth.meshio import read_obj_vertices
from facesynth.paths import data_root
from facesynth.project import BuildReport, BuildSettings, add_photos, build_project, init_project
from facesynth.project import stages as stages_module
from facesynth.rotation import rotation_angle_deg
from facesynth.template import Template

pytestmark = pytest.mark.slow

UT = data_root() / "data" / "utwente-3cam"
VIEWS = ("left", "middle", "right")
# Relative rotation of the side cameras to the middle one, recovered from automatic landmarks
# with the calibrated focal lengths, against the checkerboard rig (issue 6 target: 2 deg).
MAX_RELATIVE_ROTATION_ERR_DEG = 2.0


@dataclass
class Built:
    root: Path
    calibration: Calibration
    interrupted: BuildReport | None
    first_stages: dict[str, str]
    resumed: BuildReport
    again: BuildReport


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> Built:
    tmp = tmp_path_factory.mktemp("build")
    frames = {cam: sorted((UT / "calibration1" / cam).glob("*.jpg")) for cam in ("middle", "left", "right")}
    calibration = calibrate_checkerboard(frames).calibration
    save_calibration(tmp / "calibration.json", calibration)
    root = tmp / "subject1"
    init_project(root, subject="subject1", calibration=tmp / "calibration.json")
    add_photos(root, "neutral", [UT / "subject1" / "neutral" / f"{v}.jpg" for v in VIEWS])

    # Killed halfway: the fit stage is interrupted (as by Ctrl-C) after landmarks and pose.
    real_fit = stages_module.Builder.fit

    def killed(self: object, *args: object) -> str:
        raise KeyboardInterrupt

    stages_module.Builder.fit = killed  # type: ignore[method-assign]
    try:
        with pytest.raises(KeyboardInterrupt):
            build_project(root)
    finally:
        stages_module.Builder.fit = real_fit  # type: ignore[method-assign]
    state = json.loads((root / "expressions" / "neutral" / "build.json").read_text())
    first = {k: v["inputs"] for k, v in state["stages"].items()}
    resumed = build_project(root)
    again = build_project(root)
    return Built(root, calibration, None, first, resumed, again)


def test_build_writes_every_stage_in_its_format(built: Built, template: Template) -> None:
    folder = built.root / "expressions" / "neutral"
    ann = load_annotations(folder / "annotations.json")
    assert set(ann.images) == set(VIEWS)
    # 35 pose landmarks (no jawline, eyelids or inner lip); a few may fail the matching between views.
    assert 28 <= len(ann.points_for("pose")) <= 35
    cams = load_cameras(folder / "cameras.json")
    assert set(cams.cameras) == set(VIEWS)
    assert cams.rms_px is not None
    assert cams.rms_px < 2.0
    v = read_obj_vertices(folder / "mesh.obj")
    assert v.shape == (26719, 3)
    assert np.all(np.isfinite(v))
    # No tooth shows through the lips from any side (before the teeth were seated, 0.8 % of the
    # upper teeth's vertices did here; 12 % in a smile built from two photographs).
    assert teeth_in_front(template, v) == {"teeth_upper": 0.0, "teeth_lower": 0.0}
    assert built.resumed.warnings == {}  # one person, one expression: nothing to warn of
    assert (folder / "texture.png").is_file()
    assert "map_Kd texture.png" in (folder / "mesh.mtl").read_text()
    subject = load_subject(built.root / "subject")
    assert subject.names == ["neutral"]
    assert "M_Face" in subject.expressions["neutral"].textures


def test_relative_rotations_match_the_checkerboard_rig(built: Built) -> None:
    cams = load_cameras(built.root / "expressions" / "neutral" / "cameras.json").cameras
    for side in ("left", "right"):
        truth = built.calibration.cameras[side].R_cam_rig @ built.calibration.cameras["middle"].R_cam_rig.T  # type: ignore[operator, union-attr]
        found = cams[side].R @ cams["middle"].R.T
        err = float(rotation_angle_deg(found, truth))
        assert err <= MAX_RELATIVE_ROTATION_ERR_DEG, f"{side}: {err:.2f} deg"


def test_an_interrupted_build_resumes_where_it_stopped(built: Built) -> None:
    assert set(built.first_stages) == {"landmarks", "pose"}
    status = {(o.stage): o.status for o in built.resumed.outcomes}
    assert status == {"landmarks": "up to date", "pose": "up to date", "fit": "done", "texture": "done"}
    assert all(o.status == "up to date" for o in built.again.outcomes)
    assert built.again.ok


def test_failures_are_reported_and_lose_nothing(built: Built, tmp_path: Path) -> None:
    root = tmp_path / "copy"
    shutil.copytree(built.root, root)
    before = {p: p.read_bytes() for p in (root / "expressions" / "neutral").iterdir() if p.is_file()}
    add_photos(root, "one", [UT / "subject1" / "smile" / "middle.jpg"])
    blank = tmp_path / "left.png"
    from facesynth.images import save_image

    save_image(blank, np.full((1024, 1024, 3), 0.5))
    add_photos(root, "noface", [blank, UT / "subject1" / "smile" / "middle.jpg"])
    # ``add`` refuses a truncated photograph; one damaged in the project afterwards fails its build.
    add_photos(
        root, "corrupt", [UT / "subject1" / "smile" / "right.jpg", UT / "subject1" / "smile" / "middle.jpg"]
    )
    damaged = root / "photos" / "corrupt" / "right.jpg"
    damaged.write_bytes(damaged.read_bytes()[:3000])
    report = build_project(root)
    assert "at least 2 views" in report.failed["one"]
    assert "no face found" in report.failed["noface"]
    assert "not a readable image" in report.failed["corrupt"]
    assert "neutral" not in report.failed
    after = {
        p: p.read_bytes()
        for p in (root / "expressions" / "neutral").iterdir()
        if p.is_file() and p.name != "build.json"
    }
    assert all(before[p] == data for p, data in after.items())
    assert (root / "subject" / "subject.json").is_file()


def test_user_annotations_are_kept(built: Built, tmp_path: Path) -> None:
    root = tmp_path / "copy"
    shutil.copytree(built.root, root)
    path = root / "expressions" / "neutral" / "annotations.json"
    doc = json.loads(path.read_text())
    doc["points"] = [p for p in doc["points"] if p["label"] != "ibug30"]  # the user removed one
    path.write_text(json.dumps(doc))
    add_photos(root, "smile", [UT / "subject1" / "smile" / f"{v}.jpg" for v in VIEWS])
    report = build_project(root)
    status = {(o.expression, o.stage): o.status for o in report.outcomes}
    assert status["neutral", "landmarks"] == "kept"
    assert status["neutral", "pose"] == "done"
    assert json.loads(path.read_text()) == doc
    # The other expression starts from the hand-made marks (§5), not from the detector.
    assert status["smile", "texture"] == "done"
    smile = root / "expressions" / "smile"
    review = json.loads((smile / "transfer.json").read_text())
    assert review["source"] == "neutral"
    labels = {p.label for p in load_annotations(smile / "annotations.json").points}
    assert "ibug30" not in labels
    assert len(labels) > 50


# A morph target (the subject's expression less its neutral) may move the back of the head and
# the eyeballs by no more than this (issue 15); each expression fitted on its own moved them by
# 20-30 mm and 2-3 mm (median) on subject1.
STILL_PARTS_MAX_MM = 0.5


def test_the_smile_moves_only_what_a_smile_moves(built: Built, tmp_path: Path, template: Template) -> None:
    root = tmp_path / "smile"
    shutil.copytree(built.root, root)
    add_photos(root, "smile", [UT / "subject1" / "smile" / f"{v}.jpg" for v in VIEWS])
    report = build_project(root)
    assert report.ok, report.failed
    subject = load_subject(root / "subject")
    neutral, smile = (subject.expressions[n].vertices for n in ("neutral", "smile"))
    fitted = read_obj_vertices(root / "expressions" / "smile" / "mesh.obj")
    v = template.vertices
    skin = np.arange(template.parts["head_and_neck"][1])
    back = skin[(v[skin, 2] < -3.0) & (v[skin, 1] > v[template.landmarks68[8], 1])]  # above the chin
    eyes = np.concatenate([template.rigid_groups[g] for g in ("eye_left", "eye_right")])
    for part in (back, eyes):
        moved_mm = 10 * np.linalg.norm(smile[part] - neutral[part], axis=1)
        assert moved_mm.max() <= STILL_PARTS_MAX_MM
        # ... and the fit on its own did move them (else this would test nothing).
        assert 10 * np.median(np.linalg.norm(fitted[part] - neutral[part], axis=1)) > 1.0
    # The smile is still a smile: the mouth's corners move.
    corners = [template.landmarks68[48], template.landmarks68[54]]
    assert 10 * np.linalg.norm(smile[corners] - neutral[corners], axis=1).min() > 2.0
    log = (root / "build.log").read_text()
    assert "smile aligned to neutral" in log
    # Nothing of the mouth's inside shows through the lips (the demo's smile built before the
    # build seated it: 77 vertices of the socket and 43 of the upper gums came through).
    # ... neither in the fit nor once aligned to the neutral (which moves the lips part way back).
    for vertices in (fitted, smile):
        assert seat_mouth_inside(template, vertices).moved == {"mouth_socket": 0, "gums_and_tongue": 0}


def test_uncalibrated_rotations_match_the_rig(built: Built, tmp_path: Path) -> None:
    """Nothing known about the cameras (no hints, no intrinsics, distortion ignored): the
    relative rotations still come within the target; the focal length is reported only."""
    root = tmp_path / "uncal"
    init_project(root, subject="subject1")
    add_photos(root, "neutral", [UT / "subject1" / "neutral" / f"{v}.jpg" for v in VIEWS])
    report = build_project(root, only=["neutral"])
    assert report.ok, report.failed
    cams = load_cameras(root / "expressions" / "neutral" / "cameras.json").cameras
    for side in ("left", "right"):
        truth = built.calibration.cameras[side].R_cam_rig @ built.calibration.cameras["middle"].R_cam_rig.T  # type: ignore[operator, union-attr]
        err = float(rotation_angle_deg(cams[side].R @ cams["middle"].R.T, truth))
        assert err <= MAX_RELATIVE_ROTATION_ERR_DEG, f"{side}: {err:.2f} deg"


def test_build_until_a_stage(tmp_path: Path) -> None:
    root = tmp_path / "p"
    init_project(root, subject="s1")
    add_photos(root, "neutral", [UT / "subject1" / "neutral" / f"{v}.jpg" for v in ("left", "middle")])
    report = build_project(root, until="landmarks")
    assert [(o.stage, o.status) for o in report.outcomes] == [("landmarks", "done")]
    folder = root / "expressions" / "neutral"
    assert (folder / "annotations.json").is_file()
    assert not (folder / "cameras.json").exists()
    assert report.subject_dir is None
    with pytest.raises(ProjectError, match="until"):
        build_project(root, until="paint")


def test_person_masks_are_cut_and_the_users_own_are_kept(built: Built, tmp_path: Path) -> None:
    folder = built.root / "expressions" / "neutral"
    for view in VIEWS:
        mask = load_image(folder / "masks" / f"{view}.png")[:, :, 0] > 0.5
        # The person: more than the face, much less than the whole photograph.
        assert 0.1 < mask.mean() < 0.9, view
    state = json.loads((folder / "build.json").read_text())
    # The fit cuts them (it pulls the head's outline onto theirs); the texture stage reads them.
    assert "masks/left.png" in state["stages"]["fit"]["outputs"]
    assert "masks/left.png" not in state["stages"]["texture"]["outputs"]
    fit_message = next(o.message for o in built.resumed.outcomes if o.stage == "fit")
    assert "silhouettes" in fit_message
    assert "IoU" in fit_message
    root = tmp_path / "copy"
    shutil.copytree(built.root, root)
    folder = root / "expressions" / "neutral"
    # A fit stage that failed after cutting the masks forgets its record: its masks stay
    # the build's (cut again), not taken for the user's.
    doc = json.loads((folder / "build.json").read_text())
    del doc["stages"]["fit"]
    (folder / "build.json").write_text(json.dumps(doc))
    redo = build_project(root)
    message = next(o.message for o in redo.outcomes if o.stage == "fit")
    assert "given" not in message
    assert "3 cut" in message
    # The user replaces one mask (here: everything but a small square is background).
    own = np.zeros((1024, 1024), dtype=np.float64)
    own[400:600, 400:600] = 1.0
    save_image(folder / "masks" / "left.png", own)
    before = (folder / "masks" / "left.png").read_bytes()
    report = build_project(root)
    status = {o.stage: o.status for o in report.outcomes}
    assert status["fit"] == "done"  # the mask is an input: refitted and re-textured
    assert status["texture"] == "done"
    assert "1 given" in next(o.message for o in report.outcomes if o.stage == "fit")
    assert (folder / "masks" / "left.png").read_bytes() == before  # never overwritten
    again = build_project(root)
    assert all(o.status == "up to date" for o in again.outcomes)


def test_a_photograph_without_a_face_is_left_out_and_the_build_goes_on(tmp_path: Path) -> None:
    root = tmp_path / "p"
    init_project(root, subject="subject1")
    board = sorted((UT / "calibration1" / "left").glob("*.jpg"))[0]  # a checkerboard: no face
    shutil.copyfile(board, tmp_path / "back.jpg")
    photos = [UT / "subject1" / "neutral" / f"{v}.jpg" for v in ("left", "middle")]
    add_photos(root, "neutral", [*photos, tmp_path / "back.jpg"])
    report = build_project(root, until="pose")
    assert report.ok, report.failed
    folder = root / "expressions" / "neutral"
    assert set(load_annotations(folder / "annotations.json").images) == {"left", "middle"}
    assert set(load_cameras(folder / "cameras.json").cameras) == {"left", "middle"}
    left_out = json.loads((folder / "landmarks.json").read_text())["left_out"]
    assert set(left_out) == {"back"}
    assert "no face found" in left_out["back"]
    summary = next(o.message for o in report.outcomes if o.stage == "landmarks")
    assert "left out (no face found): back" in summary
    # With a face in only one photograph there is nothing to build from: said, not crashed.
    add_photos(root, "smile", [UT / "subject1" / "smile" / "left.jpg", tmp_path / "back.jpg"])
    report = build_project(root, only=["smile"], until="pose")
    assert "a face was found in 1 of 2 photographs" in report.failed["smile"]


def test_a_fixed_rig_is_solved_once_for_every_expression(built: Built, tmp_path: Path) -> None:
    """``camera_model: fixed-rig``: the expressions share one rig (one focal length, the same
    relative poses), it matches the checkerboard's, and a second build finds it up to date."""
    root = tmp_path / "rig"
    init_project(root, subject="subject1", settings=BuildSettings(camera_model="fixed-rig"))
    exprs = ("neutral", "smile")
    for e in exprs:
        add_photos(root, e, [UT / "subject1" / e / f"{v}.jpg" for v in VIEWS])
    report = build_project(root, until="pose")
    assert report.ok, report.failed
    docs = {e: load_cameras(root / "expressions" / e / "cameras.json") for e in exprs}
    focals = [c.f for d in docs.values() for c in d.cameras.values()]
    assert np.ptp(focals) <= 1e-9 * focals[0]
    for side in ("left", "right"):
        rel = [d.cameras[side].R @ d.cameras["middle"].R.T for d in docs.values()]
        assert float(rotation_angle_deg(rel[0], rel[1])) <= 1e-6
        truth = built.calibration.cameras[side].R_cam_rig @ built.calibration.cameras["middle"].R_cam_rig.T  # type: ignore[operator, union-attr]
        err = float(rotation_angle_deg(rel[0], truth))
        assert err <= MAX_RELATIVE_ROTATION_ERR_DEG, f"{side}: {err:.2f} deg"
    assert all(d.extra["camera_model"] == "fixed-rig" for d in docs.values())
    again = build_project(root, until="pose")
    assert {(o.expression, o.stage, o.status) for o in again.outcomes} == {
        (e, s, "up to date") for e in exprs for s in ("landmarks", "pose")
    }
    # Building one expression still solves (here: checks) the session's cameras over both.
    one = build_project(root, only=["smile"], until="pose")
    assert ("neutral", "pose", "up to date") in {(o.expression, o.stage, o.status) for o in one.outcomes}
    # Back to each expression on its own: the pose is solved again, and the focal lengths part.
    doc = json.loads((root / "project.json").read_text())
    doc["settings"]["camera_model"] = "per-photo"
    (root / "project.json").write_text(json.dumps(doc))
    alone = build_project(root, until="pose")
    assert [o.status for o in alone.outcomes if o.stage == "pose"] == ["done", "done"]
    f_alone = [load_cameras(root / "expressions" / e / "cameras.json").cameras["middle"].f for e in exprs]
    assert abs(f_alone[0] - f_alone[1]) > 1.0


def _turntables(root: Path, expression: str, tmp: Path) -> np.ndarray:
    """Before issue 13 (the head fitted to the marks alone, textured with the paper's blend of
    unmasked photographs as placed) over after (the build: silhouettes in the fit, person masks,
    registration, multi-band blend), each a turntable strip."""
    from facesynth.project.model import load_project
    from facesynth.render import TexturedMesh, turntable
    from facesynth.template import load_template
    from facesynth.texture.materials import template_textures
    from facesynth.texture.photos import load_photos

    # The same project rebuilt without silhouettes: only its fit and texture stages run again.
    old = tmp / "before"
    shutil.copytree(root, old)
    doc = json.loads((old / "project.json").read_text())
    doc.setdefault("settings", {})["silhouettes"] = False
    (old / "project.json").write_text(json.dumps(doc))
    assert build_project(old, only=[expression]).ok
    template = load_template()
    folder = load_project(old).folder(expression)
    photos = load_photos(folder.load_annotations(), folder.load_cameras(), error=ProjectError)
    mesh, before = template_textures(
        template, folder.read_vertices(), photos, 1024, blend="paper", register=False
    )
    now = load_project(root).folder(expression)
    after = {m: load_image(p) for m, p in now.texture_files().items()}
    rows = [
        turntable(mesh, {m: t.texture for m, t in before.items()}, size=256),
        turntable(TexturedMesh.from_template(template, now.read_vertices()), after, size=256),
    ]
    return np.concatenate(rows, axis=0)


def test_turntables_before_and_after(built: Built, tmp_path: Path) -> None:
    """Turntable pictures for a person to look at (artifacts/turntable_*.png): subject1's neutral
    and nersemble-038's laugh, the texture before issue 13 (top) and the build's (bottom)."""
    root = tmp_path / "nersemble"
    init_project(root, subject="nersemble-038")
    ner = data_root() / "data" / "nersemble-038"
    add_photos(root, "laugh", sorted(ner.glob("view*.png")))
    report = build_project(root)
    assert report.ok, report.failed
    out = Path(__file__).resolve().parents[2] / "artifacts"
    out.mkdir(exist_ok=True)
    for name, (r, e) in {"subject1": (built.root, "neutral"), "nersemble038": (root, "laugh")}.items():
        strip = _turntables(r, e, tmp_path / name)
        assert strip.shape == (512, 6 * 256, 3)
        assert np.all(np.isfinite(strip))
        # The frontal panel (the third) shows the head, not the grey backdrop, at its centre.
        front = strip[256 + 96 : 256 + 160, 2 * 256 + 96 : 2 * 256 + 160]
        assert np.abs(front - 0.5).max() > 0.05
        save_image(out / f"turntable_{name}.png", strip)
