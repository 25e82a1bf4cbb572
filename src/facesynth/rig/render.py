"""A rig drawn with the person's photographic textures, expression-dependent (issue 16): for
given weights, the captured expressions' textures are blended in by how close the weights are
to theirs (:meth:`PersonalRig.texture_shares`), over the neutral's, on the rig's geometry: the
paper's view-independent texture blend (§4, §3.3) driven by a rig's weights instead of the
blend's own."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import ArrayLike

from facesynth.camera import Camera
from facesynth.errors import InputError
from facesynth.expression import Subject, render_textured_blend
from facesynth.render import TexturedMesh
from facesynth.rig.model import PersonalRig
from facesynth.typing import F64

__all__ = ["render_rig", "texture_weights"]


def texture_weights(rig: PersonalRig, subject: Subject, weights: Mapping[str, float] | ArrayLike) -> F64:
    """(E,) each of ``subject``'s expressions' texture share for the rig's ``weights`` (in
    ``subject.names``' order; a captured expression the subject lacks gives its share to the
    neutral)."""
    shares = rig.texture_shares(weights, neutral=subject.neutral)
    out = np.zeros(len(subject.names))
    for name, share in shares.items():
        out[subject.index(name if name in subject.expressions else subject.neutral)] += share
    return out


def render_rig(
    camera: Camera,
    rig: PersonalRig,
    weights: Mapping[str, float] | ArrayLike,
    subject: Subject,
    mesh: TexturedMesh,
    *,
    head: tuple[ArrayLike, ArrayLike] | None = None,
    supersample: int = 2,
    background: float = 0.0,
) -> F64:
    """(H, W, 3) image of the rig posed by ``weights`` (eyes turned for its gaze shapes), seen by
    ``camera``, textured by ``subject``'s expressions (:func:`texture_weights`).

    Args:
        head: (R (3, 3), t (3,)) the head's pose: the rig's frame to the camera's world
            (``X_world = R X + t``; :class:`facesynth.rig.track.FrameFit`'s); None: the rig's
            frame is the world.
    Raises:
        InputError: the subject's meshes are not the rig's topology.
    """
    if subject.n_vertices != rig.n_vertices:
        raise InputError(f"subject: {subject.n_vertices} vertices, the rig {rig.n_vertices}")
    vertices = rig.vertices(weights)
    if head is not None:
        R = np.asarray(head[0], dtype=np.float64).reshape(3, 3)
        t = np.asarray(head[1], dtype=np.float64).reshape(3)
        vertices = vertices @ R.T + t
    return render_textured_blend(
        camera, vertices, subject, texture_weights(rig, subject, weights), mesh,
        supersample=supersample, background=background,
    )  # fmt: skip
