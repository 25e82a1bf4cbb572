"""The statistical shape prior (beyond the paper)."""

from pathlib import Path

import numpy as np
import pytest

from facesynth.errors import InputError, InsufficientDataError
from facesynth.fit import face_error_mm, fit_annotations, warp_template
from facesynth.fit.prior import UNFITTED_PREFIXES, expression_shape, fit_shape_prior, shape_modes
from facesynth.fit.surface import closest_points_on_mesh, icp_similarity
from facesynth.geometry import Similarity
from facesynth.meshio import read_obj, triangulate
from facesynth.paths import data_root
from facesynth.pose import recover_pose
from facesynth.synth import MILD_EXPRESSIONS, make_scene

MILD = list(MILD_EXPRESSIONS.values())


def test_exact_mode_combinations_are_recovered(template) -> None:
    from facesynth.template import load_ict_shape

    truth = template.vertices + 0.8 * (load_ict_shape("identity002") - template.vertices)
    truth = truth + 0.5 * (load_ict_shape("mouthSmile_L") - template.vertices)
    ids = template.landmark_set("dense112").vertices
    prior = fit_shape_prior(template, {int(v): truth[v] for v in ids})
    assert prior.coefficients["identity002"] == pytest.approx(0.8, abs=0.1)
    assert prior.coefficients["mouthSmile_L"] == pytest.approx(0.5, abs=0.1)
    assert face_error_mm(prior.vertices, truth) < 0.2


def test_an_expression_fitted_once_is_held_while_identity_is_refitted(template) -> None:
    """The stereo refits' prior: the expression found from the marks, then identity modes only,
    added to it (:func:`expression_shape`, ``base``), reach the same face."""
    from facesynth.template import load_ict_shape

    truth = template.vertices + 0.8 * (load_ict_shape("identity002") - template.vertices)
    truth = truth + 0.5 * (load_ict_shape("mouthSmile_L") - template.vertices)
    ids = template.landmark_set("dense112").vertices
    points = {int(v): truth[v] for v in ids}
    marks = fit_shape_prior(template, points)
    base = expression_shape(template, marks)
    smiled = template.vertices + 0.5 * (load_ict_shape("mouthSmile_L") - template.vertices)
    assert face_error_mm(base, smiled) < 0.3
    again = fit_shape_prior(template, points, modes=("identity",), base=base)
    assert "mouthSmile_L" not in again.coefficients
    assert again.coefficients["identity002"] == pytest.approx(0.8, abs=0.1)
    assert face_error_mm(again.vertices, truth) < 0.3


def test_gaze_and_jaw_are_not_modes_the_marks_fit() -> None:
    names, fields, sigmas = shape_modes(("expression",))
    assert "mouthSmile_L" in names
    assert not [n for n in names if n.startswith(UNFITTED_PREFIXES)]
    assert "jawOpen" not in names
    assert len(fields) == len(sigmas) == len(names)


def test_a_shape_change_moves_a_fit_by_the_modes(template) -> None:
    """From a mesh already fitted (here: one mode away from the truth), the change of the
    coefficients that the new points ask for; points that hold still ask for none."""
    from facesynth.fit.prior import fit_shape_change
    from facesynth.template import load_ict_shape

    start = template.vertices + 0.5 * (load_ict_shape("identity001") - template.vertices)
    truth = start + 1.0 * (load_ict_shape("identity004") - template.vertices)
    ids = template.landmark_set("dense112").vertices
    change = fit_shape_change(template, start, {int(v): truth[v] for v in ids})
    assert change.coefficients["identity004"] == pytest.approx(1.0, abs=0.1)
    assert abs(change.coefficients["identity001"]) < 0.1
    assert face_error_mm(change.vertices, truth) < 0.2
    still = fit_shape_change(template, start, {int(v): start[v] for v in ids})
    assert np.allclose(still.vertices, start)
    with pytest.raises(InsufficientDataError, match="at least one"):
        fit_shape_change(template, start, {})


def test_prior_input_errors(template) -> None:
    with pytest.raises(InsufficientDataError, match="at least 4"):
        fit_shape_prior(template, {0: template.vertices[0]})
    ids = template.landmark_set("pose13").vertices
    with pytest.raises(InputError, match="modes"):
        fit_shape_prior(template, {int(v): template.vertices[v] for v in ids}, modes=("hair",))


@pytest.mark.slow
def test_prior_helps_at_thirteen_points_and_does_not_hurt_at_112(template) -> None:
    rows = []
    for k in range(6):
        scene = make_scene(
            900 + k, landmarks="pose13", refine="dense112", sigma_px=0.5, expression=MILD[k % 3]
        )
        cams = recover_pose(scene.annotations).to_camera_set()
        truth = scene.truth.subject_vertices
        row = []
        for refinements in (0, 1):
            for prior in ((), ("identity", "expression")):
                fit = fit_annotations(scene.annotations, cams, template, refinements=refinements, prior=prior)
                row.append(face_error_mm(fit.vertices, truth))
        rows.append(row)
    plain13, prior13, plain112, prior112 = np.mean(rows, axis=0)
    assert prior13 < 0.8 * plain13
    assert prior112 <= plain112 * 1.05


@pytest.mark.slow
def test_prior_on_a_real_scan_outside_the_modes(template) -> None:
    """The LPS head scan is nobody the ICT modes were built from: measure by surface distance.

    The template's narrow face is aligned to the scan by similarity ICP; a landmark's "true"
    position is the scan point nearest the aligned template's landmark (approximate, but the
    same for every method); the score is the mean distance from the fitted narrow face to the
    scan surface.
    """
    scan = read_obj(data_root() / "data" / "lps-head" / "head.obj")
    S = scan.vertices * 100.0  # metres -> cm
    tris, _, _ = triangulate(scan.faces)
    face = np.arange(6706)
    nose = template.landmark_set("pose13").vertices[6]
    start = Similarity(1.0, np.eye(3), S[np.argmax(S[:, 2])] - template.vertices[nose])
    sim = icp_similarity(template.vertices[face], S, tris, start, iterations=25)
    S_t = (S - sim.t) @ sim.R / sim.scale  # the scan in the template frame

    def surface_mm(vertices: np.ndarray) -> float:
        return float(10.0 * closest_points_on_mesh(vertices[face], S_t, tris).distances.mean())

    scores = {"template": surface_mm(template.vertices)}
    for name in ("pose13", "dense112"):
        ids = template.landmark_set(name).vertices
        on_scan = closest_points_on_mesh(template.vertices[ids], S_t, tris).points
        targets = {int(v): p for v, p in zip(ids, on_scan, strict=True)}
        scores[f"{name} rbf"] = surface_mm(warp_template(template, targets).vertices)
        base = fit_shape_prior(template, targets).vertices
        scores[f"{name} prior"] = surface_mm(warp_template(template, targets, base_vertices=base).vertices)
    assert scores["pose13 rbf"] < scores["template"]
    assert scores["pose13 prior"] < scores["pose13 rbf"]
    assert scores["dense112 prior"] <= 1.05 * scores["dense112 rbf"]
    assert scores["dense112 rbf"] < scores["pose13 rbf"]
    Path(__file__).resolve().parents[2].joinpath("artifacts").mkdir(exist_ok=True)
    Path(__file__).resolve().parents[2].joinpath("artifacts", "lps_head_surface_mm.txt").write_text(
        "\n".join(f"{k}: {v:.3f}" for k, v in scores.items()) + "\n"
    )
