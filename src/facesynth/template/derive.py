"""Code that derives the template data stored in ``data/ict_facekit.json``.

The stored vertex sets are the output of these functions on the ICT-FaceKit neutral mesh; the
test suite re-derives them and checks they still agree, so the data never drifts from the code.
Run ``python -m facesynth.template.derive`` to regenerate the file after changing a rule here.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import scipy.sparse
from numpy.typing import NDArray
from scipy.sparse.csgraph import connected_components

from facesynth.template.polylines import derive_polylines

__all__ = [
    "IBUG68_POSE13",
    "build_template_data",
    "connected_ranges",
    "farthest_point_extension",
    "rigid_groups",
]

# The paper's kind of 13 pose landmarks (§2, Fig. 1a), as iBUG-68 indices. iBUG "right" is the
# subject's right (-x in the template frame).
IBUG68_POSE13: dict[str, int] = {
    "right_eye_outer": 36,
    "right_eye_inner": 39,
    "left_eye_inner": 42,
    "left_eye_outer": 45,
    "right_brow_inner": 21,
    "left_brow_inner": 22,
    "nose_tip": 30,
    "right_nose_wing": 31,
    "left_nose_wing": 35,
    "right_mouth_corner": 48,
    "left_mouth_corner": 54,
    "upper_lip": 51,
    "chin": 8,
}

# ICT-FaceKit parts by vertex range, [start, stop) (DESIGN.md).
ICT_PARTS: dict[str, tuple[int, int]] = {
    "face": (0, 9409),
    "head_and_neck": (9409, 11248),
    "mouth_socket": (11248, 13294),
    "eye_sockets": (13294, 14062),
    "gums_and_tongue": (14062, 17039),
    "teeth": (17039, 21451),
    "eyeballs": (21451, 24591),
    "lacrimal_eye_blend_occlusion": (24591, 25351),
    "eyelashes": (25351, 26719),
}

# The narrow face area (vertices 0-6705) from which the dense point set is drawn.
NARROW_FACE = (0, 6706)
N_EXTRA = 44  # 68 iBUG landmarks + 44 = the 112 points of the dense pose set


def farthest_point_extension(
    vertices: NDArray[np.float64], seeds: NDArray[np.int64], candidates: NDArray[np.int64], n: int
) -> NDArray[np.int64]:
    """Greedy farthest-point sampling: ``n`` candidates, each farthest from all chosen so far.

    Deterministic (ties go to the lowest candidate index).
    """
    pts = vertices[candidates]
    d = np.min(np.linalg.norm(pts[:, None, :] - vertices[seeds][None, :, :], axis=-1), axis=1)
    chosen: list[int] = []
    for _ in range(n):
        j = int(np.argmax(d))
        chosen.append(int(candidates[j]))
        d = np.minimum(d, np.linalg.norm(pts - pts[j], axis=1))
    return np.asarray(chosen, dtype=np.int64)


def connected_ranges(triangles: NDArray[np.int32], start: int, stop: int) -> list[tuple[int, int]]:
    """Connected components of the mesh restricted to vertices [start, stop), as id ranges.

    Raises ValueError if a component is not a contiguous range of ids (then it cannot be stored
    as ranges).
    """
    inside = (triangles.min(axis=1) >= start) & (triangles.max(axis=1) < stop)
    tri = triangles[inside] - start
    n = stop - start
    rows = tri[:, [0, 1, 2]].ravel()
    cols = tri[:, [1, 2, 0]].ravel()
    graph = scipy.sparse.coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    count, labels = connected_components(graph, directed=False)
    out = []
    for c in range(count):
        ids = np.nonzero(labels == c)[0] + start
        if ids.max() + 1 - ids.min() != len(ids):
            raise ValueError(f"component {c} of [{start}, {stop}) is not a contiguous id range")
        out.append((int(ids.min()), int(ids.max()) + 1))
    return sorted(out)


def rigid_groups(vertices: NDArray[np.float64], triangles: NDArray[np.int32]) -> dict[str, list[list[int]]]:
    """Vertex ranges of the parts that move rigidly: each eyeball (its sclera and cornea shells
    together), the upper teeth and the lower teeth (the lower ones follow the jaw)."""
    groups: dict[str, list[list[int]]] = {
        "eye_left": [],
        "eye_right": [],
        "teeth_upper": [],
        "teeth_lower": [],
    }
    for a, b in connected_ranges(triangles, *ICT_PARTS["eyeballs"]):
        side = "eye_left" if vertices[a:b, 0].mean() > 0 else "eye_right"
        groups[side].append([a, b])
    teeth = connected_ranges(triangles, *ICT_PARTS["teeth"])
    heights = np.array([vertices[a:b, 1].mean() for a, b in teeth])
    # The two rows are far apart in height (about 1.7 cm): split at the largest gap.
    order = np.sort(heights)
    cut = order[np.argmax(np.diff(order))] + 1e-9
    for (a, b), h in zip(teeth, heights, strict=True):
        groups["teeth_upper" if h > cut else "teeth_lower"].append([a, b])
    return groups


def build_template_data(
    vertices: NDArray[np.float64], landmarks68: NDArray[np.int64], triangles: NDArray[np.int32]
) -> dict[str, Any]:
    """The template data document: parts, rigid groups, the pose-13 set and the dense-112 set."""
    pose13 = {name: {"ibug68": idx, "vertex": int(landmarks68[idx])} for name, idx in IBUG68_POSE13.items()}
    landmark_set = {int(v) for v in landmarks68}
    candidates = np.array([v for v in range(*NARROW_FACE) if v not in landmark_set], dtype=np.int64)
    extra = farthest_point_extension(vertices, landmarks68.astype(np.int64), candidates, N_EXTRA)
    return {
        "format": "facesynth/template-data@1",
        "template": "ict-facekit",
        "parts": {k: list(v) for k, v in ICT_PARTS.items()},
        "narrow_face": list(NARROW_FACE),
        "rigid_groups": rigid_groups(vertices, triangles),
        "polylines": derive_polylines(
            vertices, triangles, landmarks68.astype(np.int64), face_stop=ICT_PARTS["face"][1]
        ),
        "landmark_sets": {
            "pose13": pose13,
            "dense112_extra": [int(v) for v in extra],
        },
    }


def main() -> None:
    from facesynth.meshio import read_obj, triangulate
    from facesynth.paths import ict_facekit_dir

    folder = ict_facekit_dir()
    mesh = read_obj(folder / "generic_neutral_mesh.obj")
    triangles, _, _ = triangulate(mesh.faces)
    indices = json.loads((folder / "vertex_indices.json").read_text())
    doc = build_template_data(mesh.vertices, np.asarray(indices["idx_to_landmark_verts"]), triangles)
    out = Path(__file__).with_name("data") / "ict_facekit.json"
    out.write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
