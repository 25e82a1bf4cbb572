"""facesynth: photorealistic textured 3D faces from photographs, and expression synthesis.

An implementation of Pighin, Hecker, Lischinski, Szeliski and Salesin, "Synthesizing Realistic
Facial Expressions from Photographs" (SIGGRAPH 1998), and beyond.
"""

from facesynth._threads import limit_blas_threads

limit_blas_threads()  # before numpy loads OpenBLAS: see facesynth._threads

from facesynth.annotations import (
    Annotations,
    ImageInfo,
    PointAnnotation,
    load_annotations,
    save_annotations,
)
from facesynth.camera import Camera, PaperParams
from facesynth.camera_file import CameraSet, load_cameras, save_cameras
from facesynth.errors import FacesynthError
from facesynth.pose import PoseFailure, PoseResult, compare_poses, recover_pose
from facesynth.template import Template, load_template

__version__ = "0.1.0"

__all__ = [
    "Annotations",
    "Camera",
    "CameraSet",
    "FacesynthError",
    "ImageInfo",
    "PaperParams",
    "PointAnnotation",
    "PoseFailure",
    "PoseResult",
    "Template",
    "__version__",
    "compare_poses",
    "load_annotations",
    "load_cameras",
    "load_template",
    "recover_pose",
    "save_annotations",
    "save_cameras",
]
