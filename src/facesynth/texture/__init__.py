"""Texture extraction (§3): weight maps, view-independent atlas textures, colour consistency."""

from facesynth.texture.atlas import AtlasTexture, Photo, extract_atlas
from facesynth.texture.consistency import colour_corrections
from facesynth.texture.weights import PhotoWeights, cubic_ramp, feather_map, photo_weights

__all__ = [
    "AtlasTexture",
    "Photo",
    "PhotoWeights",
    "colour_corrections",
    "cubic_ramp",
    "extract_atlas",
    "feather_map",
    "photo_weights",
]
