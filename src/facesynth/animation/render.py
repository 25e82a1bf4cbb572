"""Rendering a timeline to frames, a GIF or a video (§5, §6: any subject with the names)."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from facesynth.animation.timeline import FrameState, Timeline
from facesynth.camera import Camera
from facesynth.errors import InputError
from facesynth.expression.blend import weight_column
from facesynth.expression.model import Subject
from facesynth.expression.render_blend import (
    gaze_vertices,
    head_pose_rotation,
    pose_centre,
    render_blend,
    render_textured_blend,
)
from facesynth.render import TexturedMesh
from facesynth.rig.arkit import arkit_weights_to_ict
from facesynth.rig.model import PersonalRig
from facesynth.rig.render import texture_weights
from facesynth.rotation import view_direction, view_rotation
from facesynth.template import Template
from facesynth.template.regions import face_centre
from facesynth.typing import F64

__all__ = ["AnimationInputs", "default_camera", "load_animation_inputs", "render_frames", "write_animation"]


@dataclass(frozen=True, eq=False)
class AnimationInputs:
    """What ``facesynth animate`` plays: a timeline, the subject, and the person's rig when the
    timeline has a rig track (else None)."""

    timeline: Timeline
    subject: Subject
    rig: PersonalRig | None


def load_animation_inputs(
    timeline: str | os.PathLike[str],
    subject: str | os.PathLike[str],
    rig: str | os.PathLike[str] | None = None,
) -> AnimationInputs:
    """Load a timeline file, a subject folder and, for a timeline with a rig track, the rig in
    ``rig`` (default: the project's, ``PROJECT/rig`` beside ``PROJECT/subject``).

    Raises:
        InputError: a rig track and no rig in the folder.
        StaleRigError: the rig was made from an earlier build of the neutral.
    """
    from facesynth.animation.timeline import load_timeline
    from facesynth.expression.io import load_subject
    from facesynth.rig.io import load_current_rig

    played = load_timeline(timeline)
    person = load_subject(subject)
    found = None
    if played.tracks.get("rig"):
        folder = Path(rig) if rig else Path(subject).resolve().parent / "rig"
        found = load_current_rig(folder, person.expressions[person.neutral].vertices)
        if found is None:
            raise InputError(
                f"--rig: the timeline has a rig track and {folder} holds no rig (run facesynth rig, "
                "or give --rig)"
            )
    return AnimationInputs(played, person, found)


def default_camera(
    subject: Subject,
    size: int,
    azimuth_deg: float = 15.0,
    elevation_deg: float = 5.0,
    distance: float = 60.0,
    focal_px: float = 1200.0,
) -> Camera:
    """A portrait camera looking at the subject's face from the given view (``focal_px`` is
    for a 512² image and scales with ``size``)."""
    neutral = subject.expressions[subject.neutral].vertices
    centre = face_centre(neutral)
    R = view_rotation(azimuth_deg, elevation_deg)
    eye = centre + distance * view_direction(azimuth_deg, elevation_deg)
    return Camera.centred(R, -R @ eye, focal_px * size / 512, size, size)


def render_frames(
    timeline: Timeline,
    subject: Subject,
    template: Template,
    *,
    size: int = 512,
    fps: float | None = None,
    camera: Camera | None = None,
    supersample: int = 1,
    rig: PersonalRig | None = None,
    frames: range | None = None,
) -> Iterator[F64]:
    """Yield (size, size, 3) frames of ``timeline`` played by ``subject`` (a timeline with a
    ``rig`` track: by the person's ``rig``, textured by ``subject``'s expressions as the weights
    come near theirs, :func:`facesynth.rig.render.texture_weights`). ``frames``: only these
    frame numbers (of :meth:`Timeline.frame_times`, step 1): each frame depends on its time
    alone, so a long timeline renders in ranges anywhere and joins frame for frame
    (:mod:`facesynth.batch`).

    Raises:
        InputError: the subject lacks an expression the timeline uses (listed); a rig track
            and no rig; a range outside the timeline's frames.
    """
    subject.require(timeline.expression_names())
    plays_rig = bool(timeline.tracks.get("rig"))
    if plays_rig and rig is None:
        raise InputError("rig: the timeline has a rig track; it needs the person's rig (facesynth rig)")
    cam = camera or default_camera(subject, size)
    mesh = TexturedMesh.from_template(template)
    groups = dict(template.rigid_groups)
    times = timeline.frame_times(fps)
    if frames is not None:
        if not (
            isinstance(frames, range) and frames.step == 1 and 0 <= frames.start <= frames.stop <= len(times)
        ):
            raise InputError(f"frames: expected a range of step 1 within 0..{len(times)}, got {frames!r}")
        times = times[frames.start : frames.stop]
    for t in times:
        state = timeline.sample(float(t))
        frame_cam = (
            cam
            if state.camera is None or camera is not None
            else default_camera(subject, size, *state.camera)
        )
        if plays_rig:
            assert rig is not None
            yield _rig_frame(frame_cam, rig, subject, mesh, groups, state, supersample)
            continue
        yield render_blend(
            frame_cam,
            subject,
            weight_column(subject, state.weights),
            mesh,
            gaze_deg=(float(state.gaze_deg[0]), float(state.gaze_deg[1])),
            rigid_groups=groups,
            supersample=supersample,
            head_pose=(state.rotation_deg, state.translation),
        )


def _rig_frame(
    camera: Camera,
    rig: PersonalRig,
    subject: Subject,
    mesh: TexturedMesh,
    groups: dict[str, NDArray[np.int64]],
    state: FrameState,
    supersample: int,
) -> F64:
    """One frame of a rig track: the rig posed by the state's ARKit weights, the eyes turned by
    a gaze track on top of the rig's own, the head posed as a blend's is (about its face)."""
    weights = arkit_weights_to_ict(state.rig_weights, rig.names)
    vertices = rig.vertices(weights)
    gaze = (float(state.gaze_deg[0]), float(state.gaze_deg[1]))
    if gaze != (0.0, 0.0):
        vertices = gaze_vertices(vertices, groups, *gaze)
    R = head_pose_rotation(state.rotation_deg)
    centre = pose_centre(vertices)
    vertices = (vertices - centre) @ R.T + centre + state.translation
    shares = texture_weights(rig, subject, weights)
    return render_textured_blend(camera, vertices, subject, shares, mesh, supersample=supersample)


def write_animation(
    path: str | os.PathLike[str],
    frames: Iterator[F64],
    fps: float,
    progress: Callable[[], None] | None = None,
) -> int:
    """Write frames as ``.mp4`` (H.264 through imageio-ffmpeg's bundled ffmpeg), ``.gif``, or PNG
    files in a folder (a path without one of those suffixes). Returns the frame count."""
    out = Path(path)
    suffix = out.suffix.lower()
    count = 0
    if suffix == ".mp4":
        import imageio.v2 as imageio

        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = out.with_name(f".{out.name}.tmp.mp4")
        with imageio.get_writer(tmp, fps=fps, codec="libx264", quality=8, macro_block_size=16) as writer:
            for frame in frames:
                writer.append_data(_u8(frame))  # type: ignore[attr-defined]
                count += 1
                if progress:
                    progress()
        os.replace(tmp, out)
    elif suffix == ".gif":
        from PIL import Image

        images = []
        for frame in frames:
            images.append(Image.fromarray(_u8(frame)))
            count += 1
            if progress:
                progress()
        if not images:
            raise InputError("animation: no frames")
        tmp = out.with_name(f".{out.name}.tmp.gif")
        images[0].save(tmp, save_all=True, append_images=images[1:], duration=round(1000 / fps), loop=0)
        os.replace(tmp, out)
    else:
        from facesynth.images import save_image

        out.mkdir(parents=True, exist_ok=True)
        for frame in frames:
            save_image(out / f"frame_{count:05d}.png", frame)
            count += 1
            if progress:
                progress()
    return count


def _u8(frame: F64) -> NDArray[np.uint8]:
    return np.clip(np.round(frame * 255.0), 0, 255).astype(np.uint8)
