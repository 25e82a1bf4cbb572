"""Rendering: a z-buffer rasterizer, textured and shaded images (§3)."""

from facesynth.render.raster import Fragments, rasterize, rasterize_uv

__all__ = ["Fragments", "rasterize", "rasterize_uv"]
