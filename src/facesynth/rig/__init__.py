"""A personal ARKit-compatible rig from a built project (beyond the paper): the generic
expression shapes transferred onto the person's neutral, corrected by their captured
expressions, ARKit's names, Live Link Face takes."""

from facesynth.rig.arkit import (
    ARKIT_NAMES,
    ARKIT_ONLY,
    arkit_to_ict,
    arkit_weights_to_ict,
    ict_to_arkit,
    ict_weights_to_arkit,
)
from facesynth.rig.build import RigBuild, build_rig
from facesynth.rig.correct import Correction, correct_rig
from facesynth.rig.io import load_rig, save_rig
from facesynth.rig.livelink import Take, read_live_link_csv, write_live_link_csv
from facesynth.rig.model import EYE_LOOK_DEG, PersonalRig
from facesynth.rig.solve import WeightFit, solve_weights
from facesynth.rig.transfer import DeformationTransfer, TransferResult

__all__ = [
    "ARKIT_NAMES",
    "ARKIT_ONLY",
    "EYE_LOOK_DEG",
    "Correction",
    "DeformationTransfer",
    "PersonalRig",
    "RigBuild",
    "Take",
    "TransferResult",
    "WeightFit",
    "arkit_to_ict",
    "arkit_weights_to_ict",
    "build_rig",
    "correct_rig",
    "ict_to_arkit",
    "ict_weights_to_arkit",
    "load_rig",
    "read_live_link_csv",
    "save_rig",
    "solve_weights",
    "write_live_link_csv",
]
