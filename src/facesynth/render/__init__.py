"""Rendering: a z-buffer rasterizer, textured and shaded images (§3)."""

from facesynth.render.mesh import CornerSplit, TexturedMesh
from facesynth.render.raster import Fragments, rasterize, rasterize_uv
from facesynth.render.shade import downsample, render_lambert, render_textured, sample_texture
from facesynth.render.turntable import turntable

__all__ = [
    "CornerSplit",
    "Fragments",
    "TexturedMesh",
    "downsample",
    "rasterize",
    "rasterize_uv",
    "render_lambert",
    "render_textured",
    "sample_texture",
    "turntable",
]
