"""Warping the generic head onto 3D feature points (§2.2), keeping rigid parts rigid."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from facesynth.checks import as_array
from facesynth.errors import InputError
from facesynth.fit.rbf import KernelName, RBFInterpolant, fit_rbf
from facesynth.fit.rigid import rigidify
from facesynth.template import Template
from facesynth.typing import F64

__all__ = ["WarpResult", "warp_template"]


@dataclass(frozen=True, eq=False)
class WarpResult:
    """A warped template.

    Attributes:
        vertices: (V, 3) float64 the fitted mesh, template topology.
        interpolant: the displacement field (Eq. 3) that produced it.
        base_vertices: (V, 3) float64 the mesh the displacements were applied to (the template,
            or the template moved by a shape prior).
        constraint_error: RMS distance (cm) between constrained vertices and their targets
            (0 for exact interpolation; positive with smoothing or rigid groups).
    """

    vertices: F64
    interpolant: RBFInterpolant
    base_vertices: F64
    constraint_error: float


def warp_template(
    template: Template,
    targets: Mapping[int, ArrayLike],
    *,
    kernel: KernelName = "paper",
    smoothing: float = 0.0,
    rigid: bool = True,
    base_vertices: ArrayLike | None = None,
) -> WarpResult:
    """Move every template vertex by the RBF interpolation of the targets' displacements.

    Args:
        template: the generic head.
        targets: template vertex id -> (3,) target position (template frame).
        kernel, smoothing: see :func:`facesynth.fit.rbf.fit_rbf`.
        rigid: make the eyeballs and teeth rigid afterwards (:func:`facesynth.fit.rigid.rigidify`).
        base_vertices: (V, 3) starting mesh instead of the template (e.g. after a shape prior).
    """
    if not targets:
        raise InputError("targets: no 3D points to fit")
    base = (
        template.vertices
        if base_vertices is None
        else as_array(base_vertices, "base_vertices", template.vertices.shape)
    )
    ids = np.array(sorted(targets), dtype=np.int64)
    if ids.min() < 0 or ids.max() >= template.n_vertices:
        raise InputError(f"targets: vertex ids must lie in [0, {template.n_vertices})")
    goal = np.array([np.asarray(targets[int(v)], dtype=np.float64) for v in ids])
    if goal.shape != (len(ids), 3) or not np.all(np.isfinite(goal)):
        raise InputError("targets: expected finite (3,) positions")
    f = fit_rbf(base[ids], goal - base[ids], kernel=kernel, smoothing=smoothing)
    vertices = base + f(base)
    if rigid:
        vertices = rigidify(base, vertices, template.rigid_groups)
    err = float(np.sqrt(np.mean(np.sum((vertices[ids] - goal) ** 2, axis=1))))
    return WarpResult(vertices=vertices, interpolant=f, base_vertices=base, constraint_error=err)
