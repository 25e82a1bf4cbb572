"""Texture extraction (§3): weight maps, view-independent atlas textures, colour consistency."""

from facesynth.images import Photo
from facesynth.texture.atlas import BLENDS, AtlasTexture, TextureBlend, extract_atlas, split_bands
from facesynth.texture.consistency import colour_corrections
from facesynth.texture.cylinder import CylinderMap, extract_cylindrical
from facesynth.texture.parts import frontal_photo, opening_brightness, part_photos
from facesynth.texture.photos import load_photos
from facesynth.texture.view_dependent import ViewDependentRenderer, ViewTiles, view_tiles, view_weights
from facesynth.texture.weights import PhotoWeights, cubic_ramp, feather_map, photo_weights

__all__ = [
    "BLENDS",
    "AtlasTexture",
    "CylinderMap",
    "Photo",
    "PhotoWeights",
    "TextureBlend",
    "ViewDependentRenderer",
    "ViewTiles",
    "colour_corrections",
    "cubic_ramp",
    "extract_atlas",
    "extract_cylindrical",
    "feather_map",
    "frontal_photo",
    "load_photos",
    "opening_brightness",
    "part_photos",
    "photo_weights",
    "split_bands",
    "view_tiles",
    "view_weights",
]
