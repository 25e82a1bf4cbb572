"""What each of the iBUG-68 landmarks is used for (the template's ``landmarks68`` order).

Detected points are no fixed surface points everywhere (:mod:`facesynth.landmarks.annotate`
says why): the jawline (0-16) follows the face's silhouette as the head turns; the eyelids
(37, 38, 40, 41, 43, 44, 46, 47) and the inner lip contour (60-67) change with the expression
more than the template can follow. Those 33 are ``refine`` points (§2.3); the other 35 are the
``pose`` points of pose recovery (§2.1), and the ones a new photograph is located by.
"""

from __future__ import annotations

__all__ = ["IBUG_EYELIDS", "IBUG_INNER_LIPS", "IBUG_JAW", "IBUG_POSE", "IBUG_REFINE"]

IBUG_JAW: tuple[int, ...] = tuple(range(17))
IBUG_EYELIDS: tuple[int, ...] = (37, 38, 40, 41, 43, 44, 46, 47)
IBUG_INNER_LIPS: tuple[int, ...] = tuple(range(60, 68))
IBUG_REFINE: tuple[int, ...] = IBUG_JAW + IBUG_EYELIDS + IBUG_INNER_LIPS
# In iBUG order: the pose points' index arrays into (68, 2) landmark arrays.
IBUG_POSE: tuple[int, ...] = tuple(i for i in range(68) if i not in IBUG_REFINE)
