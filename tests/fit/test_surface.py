import numpy as np

from facesynth.fit.surface import closest_points_on_mesh, icp_similarity
from facesynth.geometry import Similarity
from facesynth.rotation import rodrigues


def test_closest_points_match_brute_force() -> None:
    rng = np.random.default_rng(0)
    # A bumpy grid surface.
    g = np.linspace(-5, 5, 21)
    X, Y = np.meshgrid(g, g)
    V = np.stack([X.ravel(), Y.ravel(), 0.3 * np.sin(X).ravel()], axis=1)
    idx = np.arange(21 * 21).reshape(21, 21)
    T = np.concatenate(
        [np.stack([idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[:-1, 1:].ravel()], 1),
         np.stack([idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()], 1)]
    )  # fmt: skip
    P = rng.uniform(-4, 4, (50, 3))
    match = closest_points_on_mesh(P, V, T)
    dense = np.stack(np.meshgrid(np.linspace(0, 1, 60), np.linspace(0, 1, 60)), -1).reshape(-1, 2)
    dense = dense[dense.sum(1) <= 1]
    samples = np.concatenate(
        [V[t[0]] + dense[:, :1] * (V[t[1]] - V[t[0]]) + dense[:, 1:] * (V[t[2]] - V[t[0]]) for t in T]
    )
    brute = np.min(np.linalg.norm(P[:, None] - samples[None], axis=-1), axis=1)
    assert np.all(match.distances <= brute + 1e-9)
    assert np.all(match.distances >= brute - 0.05)  # sampling resolution


def test_icp_recovers_a_similarity(template) -> None:
    V = template.vertices
    T = template.triangles[template.triangles.max(1) < template.regions["face"][1]]
    truth = Similarity(1.05, rodrigues([0.05, -0.08, 0.03]), np.array([0.5, -0.3, 0.2]))
    moved = truth.apply(V)
    src = V[template.region("narrow_face")[::3]]
    found = icp_similarity(src, moved, T, Similarity(1.0, np.eye(3), np.zeros(3)), iterations=30, keep=1.0)
    assert np.abs(found.apply(src) - truth.apply(src)).max() < 0.05
