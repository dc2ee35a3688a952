"""Identification: 2-DOF least squares and Monte Carlo, panel model-based and model-less.

Synthetic panel measurements come from an independent Hopf solver (dense
eigenvalues of ``A + B [a b] C`` and Brent's method), not from the
identifier's own Newton tracking.
"""
import math
import os
import time

import numpy as np
import pytest
from scipy.optimize import brentq

from bifmorph_nodes.core.analysis.stability import CONTINUOUS, SampledLoop
from bifmorph_nodes.core.identification import (
    METHOD_MODEL_BASED,
    METHOD_MODEL_LESS,
    PAPER_B_VALUES,
    BoundaryObservation,
    PanelDamageIdentifier,
    calibrate_shift_per_level,
    compare_boundaries,
    cramer_rao_bound,
    fit_two_dof_stiffness,
    identify_panel_damage,
    monte_carlo_two_dof,
)
from bifmorph_nodes.core.models.panel import PanelModel, PanelParameters, section_damage
from bifmorph_nodes.core.models.two_dof import TwoDofParameters, hopf_boundary_a
from bifmorph_nodes.core.validation import ParameterError

#: Paper's Monte Carlo (Section 2.2): standard deviations of k1, k2.
PAPER_STD = (0.0293, 0.0331)
#: Realistic measurement sigma on a: 0.05 % of |a| (a bisection to ~0.1 % width).
RELATIVE_SIGMA = 5e-4
#: b design of the panel tests: inside [-10, 2] damage at x = 1/4 stays below the
#: identifiability threshold at RELATIVE_SIGMA (5 % there moves a by < 3 sigma).
PANEL_B = tuple(np.linspace(-10.0, 2.0, 5))


# -- 2-DOF ---------------------------------------------------------------------------


def test_lsq_recovers_stiffness_exactly_from_noise_free_points():
    truth = TwoDofParameters(k1=0.9, k2=0.85)
    points = [(hopf_boundary_a(b, truth), b) for b in PAPER_B_VALUES]
    est = fit_two_dof_stiffness(points)
    assert est.converged
    assert est.k1 == pytest.approx(0.9, abs=1e-9) and est.k2 == pytest.approx(0.85, abs=1e-9)
    assert est.residual_rms < 1e-9


def test_lsq_covariance_matches_the_cramer_rao_bound_with_known_sigma():
    truth = TwoDofParameters(k1=0.9, k2=0.9)
    points = [BoundaryObservation(hopf_boundary_a(b, truth), b, 0.05) for b in PAPER_B_VALUES]
    est = fit_two_dof_stiffness(points)
    crb = cramer_rao_bound(PAPER_B_VALUES, (0.9, 0.9), 0.05)
    assert (est.k1_std, est.k2_std) == pytest.approx(crb, rel=1e-6)


def test_cramer_rao_bound_from_finite_difference_jacobian():
    b = np.array(PAPER_B_VALUES)
    h = 1e-6
    jac = np.stack([
        (hopf_boundary_a(b, TwoDofParameters(k1=0.9 + h, k2=0.9))
         - hopf_boundary_a(b, TwoDofParameters(k1=0.9 - h, k2=0.9))) / (2 * h),
        (hopf_boundary_a(b, TwoDofParameters(k1=0.9, k2=0.9 + h))
         - hopf_boundary_a(b, TwoDofParameters(k1=0.9, k2=0.9 - h))) / (2 * h)], axis=1)
    expected = np.sqrt(np.diag(np.linalg.inv(jac.T @ jac / 0.05 ** 2)))
    assert cramer_rao_bound() == pytest.approx(tuple(expected), rel=1e-6)


def test_monte_carlo_matches_the_paper_and_the_bound():
    result = monte_carlo_two_dof(sets=2000, seed=11)
    assert result.failures == 0
    for i in range(2):
        assert abs(result.mean[i] - 0.9) < 0.01
        assert abs(result.std[i] / PAPER_STD[i] - 1) < 0.30
        # 2000 sets estimate a std to ~1.6 %: allow 5 % below the bound
        assert result.std[i] >= 0.95 * result.crb[i]
        assert result.efficiency[i] == pytest.approx(result.crb[i] / result.std[i])


def test_monte_carlo_of_10000_sets_is_fast():
    start = time.perf_counter()
    result = monte_carlo_two_dof(sets=10000, seed=0)
    assert time.perf_counter() - start < 20.0
    assert result.sets == 10000 and result.failures == 0


def test_two_dof_bad_inputs_name_the_argument():
    with pytest.raises(ParameterError, match="points"):
        fit_two_dof_stiffness([(-3.0, 1.0)])
    with pytest.raises(ParameterError, match="sets"):
        monte_carlo_two_dof(sets=1)
    with pytest.raises(ParameterError, match="sigma_a"):
        monte_carlo_two_dof(sigma_a=0.0)
    with pytest.raises(ParameterError, match="sigma"):
        BoundaryObservation(-3.0, 1.0, 0.0)
    with pytest.raises(ParameterError, match="params_known"):
        fit_two_dof_stiffness([(-3.0, 1.0), (-2.9, 0.0)], params_known="healthy")


# -- panel ---------------------------------------------------------------------------


def eigen_hopf(plant, b, loop=CONTINUOUS):
    """Independent Hopf solve: Brent's method on max Re(eig) over a in [-700, -250].

    For m = 80 and b in [-10, 2] the origin is stable at -250 and unstable at -700
    (checked by the bracket), with one crossing between (the healthy boundary is
    -395 .. -485; damage only moves it towards 0).
    """
    assert loop == CONTINUOUS
    a_mat, b_vec, c_mat = plant.state_matrix(), plant.input_matrix(), plant.output_matrix_state()

    def abscissa(a):
        return np.max(np.linalg.eigvals(a_mat + np.outer(b_vec, np.array([a, b]) @ c_mat)).real)

    return brentq(abscissa, -700.0, -250.0, xtol=1e-6)  # sigma on a is ~0.2


@pytest.fixture(scope="module")
def exact_boundaries():
    """Exact a(b) on PANEL_B for the healthy, mid-damaged and quarter-damaged panel."""
    base = PanelParameters()
    scenarios = {"healthy": (), "mid": (section_damage(0.5, 0.10),),
                 "quarter": (section_damage(0.25, 0.10),)}
    return {name: np.array([eigen_hopf(PanelModel(base.with_damage(*dmg)), b) for b in PANEL_B])
            for name, dmg in scenarios.items()}


def noisy(a_exact, seed):
    rng = np.random.default_rng(seed)
    sigma = RELATIVE_SIGMA * np.abs(a_exact)
    return [BoundaryObservation(a + s * rng.standard_normal(), b, s)
            for a, s, b in zip(a_exact, sigma, PANEL_B, strict=True)]


@pytest.fixture(scope="module")
def identifier():
    return PanelDamageIdentifier(PanelParameters(), CONTINUOUS, boundary=eigen_hopf)


def identifiable_locations(result):
    return [x for x, ok in zip(result.locations, result.identifiable, strict=True) if ok]


def test_mid_damage_is_located_and_graded(identifier, exact_boundaries):
    result = identifier.identify(noisy(exact_boundaries["mid"], seed=1))
    assert result.method == METHOD_MODEL_BASED
    assert result.damage_detected and not result.low_confidence
    assert abs(result.best_location - 0.5) <= 0.05
    assert result.best_level == pytest.approx(0.10, abs=0.02)
    assert 0.5 in result.identifiable_set
    assert result.best_level_std < 0.01
    assert "damage detected" in result.summary
    assert result.points_used == len(PANEL_B)


def test_healthy_panel_reports_no_damage_without_calling_it_healthy(identifier,
                                                                    exact_boundaries):
    result = identifier.identify(noisy(exact_boundaries["healthy"], seed=2))
    assert not result.damage_detected
    levels = np.array(result.levels)[np.array(result.identifiable)]
    assert levels.size > 0 and np.all(np.abs(levels) <= 0.02)
    assert not all(result.identifiable)  # x_s = x_a = 1/2 cannot see everywhere ...
    assert "healthy" not in result.summary  # ... so the summary must not claim health
    assert "not identifiable" in result.summary


def test_quarter_damage_is_not_identifiable_and_not_reported_healthy(identifier,
                                                                     exact_boundaries):
    shift = exact_boundaries["quarter"] / exact_boundaries["healthy"] - 1
    assert np.all(np.abs(shift) < 0.01)  # paper, Fig. 14: indistinguishable (measured 0.25 %)
    result = identifier.identify(noisy(exact_boundaries["quarter"], seed=3))
    quarter = result.locations.index(0.25)
    assert not result.identifiable[quarter]
    assert not result.damage_detected
    assert "healthy" not in result.summary
    assert "not identifiable" in result.summary
    # the 5-sigma shift at b = 0 is seen but cannot be attributed: flagged, not hidden
    assert result.low_confidence


def test_identify_panel_damage_one_shot_reuses_an_identifier(identifier, exact_boundaries):
    points = noisy(exact_boundaries["mid"], seed=4)
    solves = identifier.model_solves
    result = identify_panel_damage(points, PanelParameters(), CONTINUOUS, identifier=identifier)
    assert result.damage_detected
    assert identifier.model_solves - solves <= 2 * len(PANEL_B)  # refinement only


def test_model_less_detects_mid_damage_and_not_a_healthy_repeat(exact_boundaries):
    baseline = noisy(exact_boundaries["healthy"], seed=10)
    damaged = compare_boundaries(noisy(exact_boundaries["mid"], seed=11), baseline)
    assert damaged.method == METHOD_MODEL_LESS
    assert damaged.damage_detected
    assert damaged.boundary_shift == pytest.approx(-0.0995, abs=0.01)  # DESIGN.md: -9.95 %
    assert math.isnan(damaged.best_level)
    repeat = compare_boundaries(noisy(exact_boundaries["healthy"], seed=12), baseline)
    assert not repeat.damage_detected
    assert abs(repeat.boundary_shift) < 0.002


def test_model_less_interpolates_the_baseline_between_its_points(exact_boundaries):
    """Noise-free healthy points half-way between the baseline's b: no false detection."""
    model = PanelModel(PanelParameters())
    between = np.array(PANEL_B[:-1]) + np.diff(PANEL_B) / 2
    exact = np.array([eigen_hopf(model, b) for b in between])
    baseline = [BoundaryObservation(a, b, RELATIVE_SIGMA * abs(a))
                for a, b in zip(exact_boundaries["healthy"], PANEL_B, strict=True)]
    measured = [BoundaryObservation(a, b, RELATIVE_SIGMA * abs(a))
                for a, b in zip(exact, between, strict=True)]
    result = compare_boundaries(measured, baseline)
    assert not result.damage_detected
    assert abs(result.boundary_shift) < 2e-4


def test_model_less_grades_with_a_calibration_run(exact_boundaries):
    baseline = noisy(exact_boundaries["healthy"], seed=20)
    calibration = calibrate_shift_per_level(noisy(exact_boundaries["mid"], seed=21), baseline,
                                            level=0.10)
    graded = compare_boundaries(noisy(exact_boundaries["mid"], seed=22), baseline,
                                shift_per_level=calibration)
    assert graded.best_level == pytest.approx(0.10, abs=0.02)
    assert graded.best_level_std < 0.01


def test_model_less_ignores_points_outside_the_baseline_range(exact_boundaries):
    baseline = noisy(exact_boundaries["healthy"], seed=30)
    outside = BoundaryObservation(-600.0, 50.0, 0.3)
    result = compare_boundaries([*noisy(exact_boundaries["healthy"], seed=31), outside],
                                baseline)
    assert result.points_used == len(PANEL_B)
    with pytest.raises(ParameterError, match="baseline range"):
        compare_boundaries([outside], baseline)


def test_panel_bad_inputs_name_the_argument():
    with pytest.raises(ParameterError, match="candidate_locations"):
        PanelDamageIdentifier(PanelParameters(), CONTINUOUS, candidate_locations=[0.3141],
                              boundary=eigen_hopf)
    with pytest.raises(ParameterError, match="loop"):
        PanelDamageIdentifier(PanelParameters(), "continuous", boundary=eigen_hopf)
    with pytest.raises(ParameterError, match="baseline_params"):
        PanelDamageIdentifier(None, CONTINUOUS)
    with pytest.raises(ParameterError, match="points"):
        PanelDamageIdentifier(PanelParameters(), CONTINUOUS, boundary=eigen_hopf).identify([])
    with pytest.raises(ParameterError, match="shift_per_level"):
        compare_boundaries([BoundaryObservation(-400.0, 0.0, 0.2)],
                           [BoundaryObservation(-400.0, 0.0, 0.2)], shift_per_level=0.0)


@pytest.mark.slow
def test_detector_budget_sampled_loop_m80_nine_points():
    """The detector's budget: 9 points, 39 candidates, sampled loop h = 0.0005, < 10 s.

    Work counts are asserted always; wall time only with single-threaded BLAS
    (``OPENBLAS_NUM_THREADS=1``): on this 2-core machine under load, OpenBLAS
    threads on ~160 x 160 matrices make each LU/eigenvalue call 6-30x slower.
    """
    loop = SampledLoop(0.0005)
    b_values = np.linspace(-10.0, 2.0, 9)
    truth = PanelDamageIdentifier(PanelParameters().with_damage(section_damage(0.5, 0.1)), loop)
    rng = np.random.default_rng(5)
    points = []
    for b in b_values:
        a = truth.healthy_point(b).a  # the damaged panel's own boundary, same solver family
        sigma = RELATIVE_SIGMA * abs(a)
        points.append(BoundaryObservation(a + sigma * rng.standard_normal(), b, sigma))
    identifier = PanelDamageIdentifier(PanelParameters(), loop)
    start = time.perf_counter()
    first = identifier.identify(points[:5])
    first_time = time.perf_counter() - start
    solves = identifier.model_solves
    start = time.perf_counter()
    full = identifier.identify(points)
    second_time = time.perf_counter() - start
    assert first.damage_detected and full.damage_detected
    assert full.best_location == 0.5 and full.best_level == pytest.approx(0.10, abs=0.02)
    assert len(full.locations) == 39
    assert solves <= identifier.refine_candidates * 5
    assert identifier.model_solves - solves <= identifier.refine_candidates * 9
    if os.environ.get("OPENBLAS_NUM_THREADS") == "1":
        assert first_time < 10.0 and second_time < 10.0, (first_time, second_time)
