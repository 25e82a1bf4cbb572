"""Person masks: which pixels of a photograph are the person, which the background (beyond the
paper: its photographs had the background removed by hand)."""

from facesynth.masks.core import marked_face
from facesynth.masks.grabcut import MaskOptions, PersonMask, person_mask
from facesynth.masks.outline import mask_outline

__all__ = ["MaskOptions", "PersonMask", "marked_face", "mask_outline", "person_mask"]
