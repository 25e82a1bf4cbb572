"""Exports: meshes in the template's topology."""

from facesynth.export.obj import write_obj, write_textured_obj

__all__ = ["write_obj", "write_textured_obj"]
