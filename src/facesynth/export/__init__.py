"""Exports: meshes in the template's topology (OBJ), and whole subjects as glTF 2.0 binaries."""

from facesynth.export.gltf import GlbSummary, timeline_weights, write_glb
from facesynth.export.obj import read_mtl_textures, write_obj, write_textured_obj

__all__ = [
    "GlbSummary",
    "read_mtl_textures",
    "timeline_weights",
    "write_glb",
    "write_obj",
    "write_textured_obj",
]
