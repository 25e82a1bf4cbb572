"""ARKit's 52 blend shape names and their mapping to ICT-FaceKit's 53 expression shapes.

ARKit (``ARFaceAnchor.BlendShapeLocation``) names a face's motion in 52 coefficients in [0, 1];
Live Link Face, MediaPipe's face landmarker and most engines speak them. ICT-FaceKit's shapes
carry the same names in its own spelling (``eyeBlink_L`` for ``eyeBlinkLeft``), with three
differences, each handled the same way everywhere in facesynth:

- ``browInnerUp`` and ``cheekPuff`` are one shape in ARKit and a left and a right one in ICT:
  the ARKit weight drives both ICT shapes; from ICT weights, ARKit's is their mean.
- ``tongueOut`` has no ICT shape: a rig carries it only when a captured expression is assigned
  to it (:func:`facesynth.rig.build_rig`'s ``assign``); otherwise its weight moves nothing.
- Left and right are the person's own (ICT's ``_L`` moves the side at +x in the template's
  frame, the person's left, as ARKit's ``Left`` does: its coefficients are named from the
  face's point of view).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from facesynth.errors import InputError

__all__ = [
    "ARKIT_NAMES",
    "ARKIT_ONLY",
    "arkit_to_ict",
    "arkit_weights_to_ict",
    "ict_to_arkit",
    "ict_weights_to_arkit",
]

# Apple's order (ARFaceAnchor.BlendShapeLocation as Unreal's EARFaceBlendShape numbers it,
# the order of Live Link Face's CSV columns).
ARKIT_NAMES: tuple[str, ...] = (
    "eyeBlinkLeft",
    "eyeLookDownLeft",
    "eyeLookInLeft",
    "eyeLookOutLeft",
    "eyeLookUpLeft",
    "eyeSquintLeft",
    "eyeWideLeft",
    "eyeBlinkRight",
    "eyeLookDownRight",
    "eyeLookInRight",
    "eyeLookOutRight",
    "eyeLookUpRight",
    "eyeSquintRight",
    "eyeWideRight",
    "jawForward",
    "jawLeft",
    "jawRight",
    "jawOpen",
    "mouthClose",
    "mouthFunnel",
    "mouthPucker",
    "mouthLeft",
    "mouthRight",
    "mouthSmileLeft",
    "mouthSmileRight",
    "mouthFrownLeft",
    "mouthFrownRight",
    "mouthDimpleLeft",
    "mouthDimpleRight",
    "mouthStretchLeft",
    "mouthStretchRight",
    "mouthRollLower",
    "mouthRollUpper",
    "mouthShrugLower",
    "mouthShrugUpper",
    "mouthPressLeft",
    "mouthPressRight",
    "mouthLowerDownLeft",
    "mouthLowerDownRight",
    "mouthUpperUpLeft",
    "mouthUpperUpRight",
    "browDownLeft",
    "browDownRight",
    "browInnerUp",
    "browOuterUpLeft",
    "browOuterUpRight",
    "cheekPuff",
    "cheekSquintLeft",
    "cheekSquintRight",
    "noseSneerLeft",
    "noseSneerRight",
    "tongueOut",
)
# ARKit shapes that ICT-FaceKit has no shape for.
ARKIT_ONLY: tuple[str, ...] = ("tongueOut",)
# ARKit shapes that are a left and a right shape in ICT.
_SPLIT = ("browInnerUp", "cheekPuff")
# ARKit shapes whose Left / Right is a direction of motion, not a side of the face.
_DIRECTIONS = ("jawLeft", "jawRight", "mouthLeft", "mouthRight")


def arkit_to_ict(name: str) -> tuple[str, ...]:
    """The ICT shapes an ARKit shape drives (none for :data:`ARKIT_ONLY`).

    Raises:
        InputError: not one of :data:`ARKIT_NAMES`.
    """
    if name not in ARKIT_NAMES:
        raise InputError(f"ARKit shape: expected one of the 52 ARKit names, got {name!r}")
    if name in ARKIT_ONLY:
        return ()
    if name in _SPLIT:
        return (f"{name}_L", f"{name}_R")
    if name in _DIRECTIONS:
        return (name,)
    for side, suffix in (("Left", "_L"), ("Right", "_R")):
        if name.endswith(side):
            return (name[: -len(side)] + suffix,)
    return (name,)


def ict_to_arkit(name: str) -> str:
    """The ARKit shape an ICT shape belongs to (``eyeBlink_L`` -> ``eyeBlinkLeft``,
    ``cheekPuff_R`` -> ``cheekPuff``).

    Raises:
        InputError: no ARKit shape has it.
    """
    for base, suffix in (("_L", "Left"), ("_R", "Right")):
        if name.endswith(base):
            stem = name[: -len(base)]
            out = stem if stem in _SPLIT else stem + suffix
            break
    else:
        out = name
    if out not in ARKIT_NAMES or name not in arkit_to_ict(out):
        raise InputError(f"ICT shape {name!r}: no ARKit shape drives it")
    return out


def arkit_weights_to_ict(weights: Mapping[str, float], ict_names: Sequence[str]) -> dict[str, float]:
    """ICT shape -> weight for ARKit ``weights`` (missing ARKit names are 0; ICT shapes outside
    ``ict_names`` are dropped).

    Raises:
        InputError: a name that is not ARKit's.
    """
    wanted = set(ict_names)
    out = dict.fromkeys(ict_names, 0.0)
    for name, w in weights.items():
        for ict in arkit_to_ict(name):
            if ict in wanted:
                out[ict] = float(w)
    return out


def ict_weights_to_arkit(weights: Mapping[str, float]) -> dict[str, float]:
    """ARKit shape -> weight for ICT ``weights``: each ARKit shape's, the mean of its ICT
    shapes' (every ARKit name is present; ``tongueOut`` 0 unless given under its own name)."""
    sums = dict.fromkeys(ARKIT_NAMES, 0.0)
    counts = dict.fromkeys(ARKIT_NAMES, 0)
    for name, w in weights.items():
        if name in ARKIT_ONLY:
            sums[name], counts[name] = float(w), 1
            continue
        arkit = ict_to_arkit(name)
        sums[arkit] += float(w)
        counts[arkit] += 1
    return {n: sums[n] / counts[n] if counts[n] else 0.0 for n in ARKIT_NAMES}
