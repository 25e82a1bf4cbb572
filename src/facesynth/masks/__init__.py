"""Person masks: which pixels of a photograph are the person, which the background (beyond the
paper: its photographs had the background removed by hand)."""

from facesynth.masks.grabcut import MaskOptions, PersonMask, person_mask

__all__ = ["MaskOptions", "PersonMask", "person_mask"]
