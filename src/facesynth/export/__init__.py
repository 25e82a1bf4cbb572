"""Exports: whole subjects as glTF 2.0 binaries (.glb) with morph targets and an animation.

OBJ and MTL files are written by :mod:`facesynth.meshio`, low in the house, since the build
writes them too.
"""

from facesynth.export.gltf import GlbSummary, HeadMotion, timeline_motion, timeline_weights, write_glb

__all__ = ["GlbSummary", "HeadMotion", "timeline_motion", "timeline_weights", "write_glb"]
