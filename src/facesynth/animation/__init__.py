"""Animation (§5): Bézier timing, keyframed timelines (blends of expressions, or a rig's take)."""

from facesynth.animation.easing import EASE, EASE_IN_OUT, LINEAR, Bezier
from facesynth.animation.render import (
    AnimationInputs,
    default_camera,
    load_animation_inputs,
    render_frames,
    write_animation,
)
from facesynth.animation.take import take_timeline
from facesynth.animation.timeline import (
    TIMELINE_FORMAT,
    FrameState,
    Keyframe,
    Timeline,
    load_timeline,
    save_timeline,
)

__all__ = [
    "EASE",
    "EASE_IN_OUT",
    "LINEAR",
    "TIMELINE_FORMAT",
    "AnimationInputs",
    "Bezier",
    "FrameState",
    "Keyframe",
    "Timeline",
    "default_camera",
    "load_animation_inputs",
    "load_timeline",
    "render_frames",
    "save_timeline",
    "take_timeline",
    "write_animation",
]
