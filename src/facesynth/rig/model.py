"""A person's rig: their neutral and one shape per ICT expression (and any ARKit-only shape
assigned from a captured expression), with the eyeballs turned for the gaze shapes."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from facesynth.checks import as_array
from facesynth.errors import InputError
from facesynth.rig.arkit import ARKIT_NAMES, arkit_to_ict
from facesynth.rotation import rodrigues
from facesynth.typing import F64

__all__ = ["EYE_LOOK_DEG", "PersonalRig"]

# How far an eye turns at a gaze shape's full weight (degrees): ARKit leaves it to the rig;
# these are the usual ranges of a comfortable gaze (Live Link Face's eye yaw reaches about 30
# degrees sideways and 25 up or down).
EYE_LOOK_DEG = {"Out": 30.0, "In": 30.0, "Up": 25.0, "Down": 25.0}


@dataclass(frozen=True, eq=False)
class PersonalRig:
    """A person's blendshape rig on the template's topology.

    ``vertices(w) = neutral + sum_s w_s deltas_s``, then each eyeball turned about its centre by
    the gaze its ``eyeLook*`` weights say (:data:`EYE_LOOK_DEG`; ICT's gaze shapes move the
    lids, not the eyeballs).

    Attributes:
        names: (S,) shape names (ICT's, e.g. ``jawOpen``, ``eyeBlink_L``; ``tongueOut`` when a
            captured expression was assigned to it).
        neutral: (V, 3) float64 the person's neutral.
        deltas: (S, V, 3) float64 each shape minus the neutral.
        eyes: ``eye_left`` / ``eye_right`` -> (N,) int64 eyeball vertex ids (the person's left
            is +x).
        captured: captured expression -> its weights (shape name -> weight), as fitted.
        eye_look_deg: how far an eye turns at a gaze shape's full weight (``Out``, ``In``,
            ``Up``, ``Down``; :data:`EYE_LOOK_DEG` by default).
    """

    names: tuple[str, ...]
    neutral: F64
    deltas: F64
    eyes: Mapping[str, NDArray[np.int64]] = field(default_factory=dict)
    captured: Mapping[str, Mapping[str, float]] = field(default_factory=dict)
    eye_look_deg: Mapping[str, float] = field(default_factory=lambda: dict(EYE_LOOK_DEG))

    def __post_init__(self) -> None:
        n = as_array(self.neutral, "neutral", ("V", 3), finite=True)
        d = as_array(self.deltas, "deltas", (len(self.names), n.shape[0], 3), finite=True)
        if len(set(self.names)) != len(self.names):
            raise InputError("names: expected each shape once")
        object.__setattr__(self, "neutral", n)
        object.__setattr__(self, "deltas", d)
        for side in self.eyes:
            if side not in ("eye_left", "eye_right"):
                raise InputError(f"eyes: expected 'eye_left' and 'eye_right', got {side!r}")
        if set(self.eye_look_deg) != set(EYE_LOOK_DEG) or not all(
            np.isfinite(float(v)) and 0.0 <= float(v) <= 90.0 for v in self.eye_look_deg.values()
        ):
            raise InputError(f"eye_look_deg: expected degrees in [0, 90] for {sorted(EYE_LOOK_DEG)}")

    @property
    def n_vertices(self) -> int:
        return int(self.neutral.shape[0])

    def weight_vector(self, weights: Mapping[str, float] | ArrayLike) -> F64:
        """(S,) the weights in :attr:`names`' order, from a name -> weight mapping (missing
        names 0) or an (S,) array.

        Raises:
            InputError: an unknown name, a weight that is not finite, an array of another length.
        """
        if isinstance(weights, Mapping):
            index = {n: i for i, n in enumerate(self.names)}
            out = np.zeros(len(self.names))
            for name, w in weights.items():
                if name not in index:
                    raise InputError(f"weights: the rig has no shape {name!r}")
                out[index[name]] = float(w)
        else:
            out = np.asarray(weights, dtype=np.float64).reshape(-1)
            if out.shape != (len(self.names),):
                raise InputError(f"weights: expected ({len(self.names)},), got {out.shape}")
        if not np.all(np.isfinite(out)):
            raise InputError("weights: expected finite numbers")
        return out

    def blend(self, weights: Mapping[str, float] | ArrayLike) -> F64:
        """(V, 3) ``neutral + sum_s w_s deltas_s`` (no eye rotation)."""
        w = self.weight_vector(weights)
        out: F64 = self.neutral + np.tensordot(w, self.deltas, axes=1)
        return out

    def gaze_deg(self, weights: Mapping[str, float] | ArrayLike) -> dict[str, tuple[float, float]]:
        """Per eye (yaw toward the person's left, pitch up) in degrees from the gaze weights."""
        w = dict(zip(self.names, self.weight_vector(weights), strict=True))
        look = self.eye_look_deg
        out = {}
        for eye, s in (("eye_left", "_L"), ("eye_right", "_R")):
            # Looking out turns the left eye to the person's left and the right eye to the right.
            sign = 1.0 if s == "_L" else -1.0
            yaw = sign * (
                float(look["Out"]) * w.get(f"eyeLookOut{s}", 0.0)
                - float(look["In"]) * w.get(f"eyeLookIn{s}", 0.0)
            )
            pitch = float(look["Up"]) * w.get(f"eyeLookUp{s}", 0.0) - float(look["Down"]) * w.get(
                f"eyeLookDown{s}", 0.0
            )
            out[eye] = (yaw, pitch)
        return out

    def texture_shares(
        self, weights: Mapping[str, float] | ArrayLike, neutral: str = "neutral"
    ) -> dict[str, float]:
        """How much of each captured expression's texture to blend in for ``weights``, so that
        wrinkles and teeth appear as the face makes that expression's shape: the weights written
        as a blend of the captured expressions' own weights (non-negative least squares,
        ``w ~ sum_k s_k c_k``, the paper's blend of §4 read backwards), the shares ``s`` scaled
        to sum to at most 1, and ``neutral`` (its key) taking the rest. At a captured
        expression's weights its texture is shown whole, at half of them half of it."""
        from scipy.optimize import nnls

        if neutral in self.captured:
            raise InputError(f"neutral: {neutral!r} is also a captured expression's name")
        w = self.weight_vector(weights)
        names = [k for k, cw in self.captured.items() if any(v > 0.0 for v in cw.values())]
        if not names:
            return {neutral: 1.0}
        C = np.stack([self.weight_vector(self.captured[k]) for k in names], axis=1)  # (S, K)
        share, _ = nnls(C, w)
        total = float(share.sum())
        if total > 1.0:
            share = share / total
        return {
            neutral: max(0.0, 1.0 - float(share.sum())),
            **dict(zip(names, (float(x) for x in share), strict=True)),
        }

    def arkit_deltas(self) -> dict[str, F64]:
        """ARKit name -> (V, 3) the displacement its weight 1 makes, for all 52 names in Apple's
        order (:mod:`facesynth.rig.arkit`): a shape that is two ICT shapes is both at once; a
        gaze shape includes its eyeball's turn (as a straight-line displacement: a morph target
        cannot turn, so at half weight a 30-degree turn leaves the eyeball's front 3.4 % of its
        radius inside the sphere, 1 - cos 15 degrees); an ARKit shape the rig lacks
        (``tongueOut`` unassigned) moves nothing.
        """
        index = {n: i for i, n in enumerate(self.names)}
        out: dict[str, F64] = {}
        for name in ARKIT_NAMES:
            parts = [n for n in (arkit_to_ict(name) or (name,)) if n in index]
            if not parts:
                out[name] = np.zeros_like(self.neutral)
                continue
            weights = dict.fromkeys(parts, 1.0)
            out[name] = self.vertices(weights) - self.neutral
        return out

    def made_from(self, neutral: ArrayLike) -> bool:
        """Whether the rig was made from this ``neutral`` (V, 3) (False for a neutral built
        again since: the rig is stale and must be made again)."""
        n = np.asarray(neutral, dtype=np.float64)
        return n.shape == self.neutral.shape and bool(np.allclose(self.neutral, n, atol=1e-6))

    def vertices(self, weights: Mapping[str, float] | ArrayLike) -> F64:
        """(V, 3) the rig posed by ``weights``: the blend, eyeballs turned for the gaze."""
        out = self.blend(weights)
        for eye, (yaw, pitch) in self.gaze_deg(weights).items():
            ids = self.eyes.get(eye)
            if ids is None or (yaw == 0.0 and pitch == 0.0):
                continue
            R = rodrigues([0.0, np.radians(yaw), 0.0]) @ rodrigues([-np.radians(pitch), 0.0, 0.0])
            centre = out[ids].mean(axis=0)
            out[ids] = (out[ids] - centre) @ R.T + centre
        return out
