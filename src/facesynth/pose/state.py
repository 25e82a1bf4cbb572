"""Camera and point unknowns of pose recovery in the paper's parametrization (§2.1)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from facesynth.camera import Camera
from facesynth.geometry import Similarity
from facesynth.pose.problem import PoseProblem
from facesynth.typing import F64

__all__ = ["PoseState"]


@dataclass(eq=False)
class PoseState:
    """Mutable solver state: K cameras as ``(R, t_x, t_y, eta, s)`` and P points.

    Attributes:
        R: (K, 3, 3) world-to-camera rotations.
        tx, ty: (K,) first two translation entries.
        eta: (K,) inverse distances ``1 / t_z``.
        s: (K,) scale factors ``f eta``.
        points: (P, 3) 3D feature points.
    """

    R: F64
    tx: F64
    ty: F64
    eta: F64
    s: F64
    points: F64

    def copy(self) -> PoseState:
        return PoseState(
            self.R.copy(),
            self.tx.copy(),
            self.ty.copy(),
            self.eta.copy(),
            self.s.copy(),
            self.points.copy(),
        )

    @property
    def focal(self) -> F64:
        """(K,) focal lengths ``s / eta``."""
        return self.s / self.eta

    def is_finite(self) -> bool:
        return bool(
            all(np.all(np.isfinite(a)) for a in (self.R, self.tx, self.ty, self.eta, self.s, self.points))
        )

    def residuals(self, problem: PoseProblem, xy_centred: F64) -> F64:
        """(M, 2) reprojection residuals in pixels (predicted minus observed), Eq. (1)."""
        c, i = problem.obs_cam, problem.obs_pt
        q = np.einsum("mij,mj->mi", self.R[c], self.points[i])
        den = 1.0 + self.eta[c] * q[:, 2]
        u = self.s[c] * (q[:, 0] + self.tx[c]) / den
        v = self.s[c] * (q[:, 1] + self.ty[c]) / den
        return np.stack([u, v], axis=1) - xy_centred

    def depth_factors(self, problem: PoseProblem) -> F64:
        """(M,) ``1 + eta r_z . p`` = depth / t_z of each observation; positive in front."""
        c, i = problem.obs_cam, problem.obs_pt
        rz = self.R[c, 2]
        return 1.0 + self.eta[c] * np.einsum("mj,mj->m", rz, self.points[i])  # type: ignore[no-any-return]

    def cameras(self, problem: PoseProblem) -> list[Camera]:
        """The state's cameras (``t_z = 1 / eta``, ``f = s / eta``)."""
        out = []
        for k in range(problem.n_cameras):
            out.append(
                Camera(
                    R=self.R[k],
                    t=np.array([self.tx[k], self.ty[k], 1.0 / self.eta[k]]),
                    f=float(self.s[k] / self.eta[k]),
                    cx=float(problem.cx[k]),
                    cy=float(problem.cy[k]),
                    width=int(problem.width[k]),
                    height=int(problem.height[k]),
                )
            )
        return out

    @classmethod
    def from_cameras(cls, cameras: list[Camera], points: F64) -> PoseState:
        params = [c.to_paper() for c in cameras]
        return cls(
            R=np.stack([p.R for p in params]),
            tx=np.array([p.tx for p in params]),
            ty=np.array([p.ty for p in params]),
            eta=np.array([p.eta for p in params]),
            s=np.array([p.s for p in params]),
            points=np.array(points, dtype=np.float64),
        )

    def transform_world(self, sim: Similarity) -> None:
        """Re-express the state in the world ``X' = scale Q X + tau`` (images unchanged).

        With ``X_cam' = scale X_cam``: ``R' = R Q^T``, ``t' = scale t - R' tau``; ``f`` is
        unchanged, so ``eta' = eta / scale`` and ``s' = s / scale``.
        """
        Q, tau, a = sim.R, sim.t, sim.scale
        R_new = self.R @ Q.T
        t = np.stack([self.tx, self.ty, 1.0 / self.eta], axis=1)
        t_new = a * t - np.einsum("kij,j->ki", R_new, tau)
        focal = self.focal
        self.R = R_new
        self.tx, self.ty = t_new[:, 0], t_new[:, 1]
        self.eta = 1.0 / t_new[:, 2]
        self.s = focal * self.eta
        self.points = sim.apply(self.points)
