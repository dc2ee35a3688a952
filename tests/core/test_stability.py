"""Loop descriptors, closed-loop matrices and critical eigenvalues (core.stability).

Independent references: the paper's Jacobian A + BG of Section 2.2 written
out by hand, ``expm`` of the continuous closed loop, the characteristic
equation of a delayed sampled loop, and finite differences of the spectrum.
"""
from __future__ import annotations

import cmath
import math

import numpy as np
import pytest
import scipy.linalg as sl

from bifmorph_nodes.core.analysis.stability import (
    ContinuousLoop,
    SampledLoop,
    closed_loop_matrix,
    critical_eigenvalue,
    eigenvalues,
    loop_matrices,
    tracked_eigenvalue,
)
from bifmorph_nodes.core.models.panel import PanelModel
from bifmorph_nodes.core.models.two_dof import TwoDofModel
from bifmorph_nodes.core.validation import ParameterError


@pytest.fixture(scope="module")
def two_dof():
    return TwoDofModel()


@pytest.fixture(scope="module")
def panel():
    return PanelModel()


def paper_jacobian(a, b):
    """A + BG of Section 2.2 for m = k = c = 1, typed in from the paper."""
    return np.array([[0, 0, 1, 0], [0, 0, 0, 1], [-2, 1, -2, 1],
                     [a + 1, b - 1, 1, -1]], dtype=float)


# -- descriptors -------------------------------------------------------------------------

@pytest.mark.parametrize("kwargs, name", [
    (dict(period=0.0), "period"), (dict(period=-1e-3), "period"),
    (dict(period=1e-3, latency=-1), "latency"), (dict(period=1e-3, latency=1.5), "latency"),
    (dict(period=1e-3, substeps=0), "substeps"), (dict(period=1e-3, hold="foh"), "hold"),
])
def test_sampled_loop_rejects_bad_arguments_by_name(kwargs, name):
    with pytest.raises(ParameterError, match=name):
        SampledLoop(**kwargs)


def test_loops_are_frozen_hashable_and_equal_by_value():
    loop = SampledLoop(5e-4, latency=1)
    assert loop == SampledLoop(period=5e-4, latency=1, substeps=1, hold="zoh")
    assert {loop: 1}[SampledLoop(5e-4, 1)] == 1
    with pytest.raises(AttributeError):
        loop.period = 1.0
    assert ContinuousLoop() == ContinuousLoop()


def test_bad_plant_loop_and_gains_are_named(two_dof):
    with pytest.raises(ParameterError, match="plant"):
        closed_loop_matrix("panel", 0.0, 0.0)
    with pytest.raises(ParameterError, match="loop"):
        closed_loop_matrix(two_dof, 0.0, 0.0, loop="continuous")
    with pytest.raises(ParameterError, match="a must be finite"):
        closed_loop_matrix(two_dof, math.nan, 0.0)
    with pytest.raises(ParameterError, match="b must be a real number"):
        eigenvalues(two_dof, 0.0, "1")


# -- matrices ------------------------------------------------------------------------------

def test_continuous_closed_loop_is_the_papers_jacobian(two_dof):
    for a, b in [(-3.0, 1.0), (0.5, -2.0), (0.0, 0.0)]:
        np.testing.assert_allclose(closed_loop_matrix(two_dof, a, b), paper_jacobian(a, b),
                                   atol=1e-14)


def test_zero_order_hold_is_the_exact_sampled_closed_loop(two_dof):
    h, a, b = 0.05, -2.0, 0.5
    a_mat = paper_jacobian(0.0, 0.0)
    phi = sl.expm(a_mat * h)
    gamma = np.linalg.solve(a_mat, (phi - np.eye(4)) @ np.array([0, 0, 0, 1.0]))
    expected = phi + np.outer(gamma, [a, b, 0, 0])
    np.testing.assert_allclose(closed_loop_matrix(two_dof, a, b, SampledLoop(h)), expected,
                               rtol=1e-12, atol=1e-14)


def test_zoh_open_loop_eigenvalues_are_exponentials_of_the_continuous_ones(panel):
    # the scaled expm must stay accurate on the stiff m = 80 panel (|lambda h| up to 260)
    h = 0.01
    lam = np.linalg.eigvals(panel.state_matrix())
    z = eigenvalues(panel, 0.0, 0.0, SampledLoop(h))
    expected = np.exp(lam * h)
    for value in expected:
        assert np.min(np.abs(z - value)) < 1e-8


def test_latency_satisfies_the_delayed_characteristic_equation(two_dof):
    # z^d (z I - Phi) X = Gamma K C X  <=>  det(z^d (z I - Phi) - Gamma K C) = 0
    h, a, b = 0.1, -2.5, 0.8
    mats0 = loop_matrices(two_dof, SampledLoop(h))
    kc = a * mats0.output[0] + b * mats0.output[1]
    for d in (1, 3):
        z_all = eigenvalues(two_dof, a, b, SampledLoop(h, latency=d))
        assert z_all.shape == (4 + d,)
        for z in z_all:
            if abs(z) < 1e-12:
                continue
            m = z ** d * (z * np.eye(4) - mats0.base) - np.outer(mats0.input, kc)
            assert abs(np.linalg.det(m)) < 1e-9 * max(1.0, abs(z)) ** (4 * (d + 1))


def test_integrator_hold_converges_to_zoh_at_second_order(panel):
    pytest.importorskip("bifmorph_nodes.core.loop.integrator")
    h, a = 0.002, -475.0  # past the boundary: the flutter pair is the critical one
    exact = critical_eigenvalue(panel, a, 0.0, SampledLoop(h)).growth_rate
    errors = [abs(critical_eigenvalue(panel, a, 0.0,
                                      SampledLoop(h, substeps=s, hold="integrator")).growth_rate
                  - exact) for s in (1, 2)]
    assert errors[1] < errors[0] / 3.0  # order 2: ratio 4 (measured 4.0)


def test_open_loop_is_cached_per_plant_and_loop(panel):
    loop = SampledLoop(7e-4)
    assert loop_matrices(panel, loop) is loop_matrices(panel, SampledLoop(7e-4))
    assert loop_matrices(panel, loop) is not loop_matrices(PanelModel(), loop)


# -- critical eigenvalue ---------------------------------------------------------------------

def test_critical_eigenvalue_is_the_spectral_abscissa_with_its_gradient(panel):
    a, b = -475.0, 1.0  # past the Hopf point: the flutter pair leads the stiff modes
    crit = critical_eigenvalue(panel, a, b)
    lam = np.linalg.eigvals(closed_loop_matrix(panel, a, b))
    assert crit.growth_rate == pytest.approx(lam.real.max(), abs=1e-8)
    assert crit.frequency == pytest.approx(abs(crit.eigenvalue.imag))
    assert crit.unstable_count == int(np.sum(lam.real > 1e-6))
    eps = 1e-3
    for i, (da, db) in enumerate([(eps, 0.0), (0.0, eps)]):
        up = tracked_eigenvalue(panel, a + da, b + db, crit.eigenvalue).growth_rate
        down = tracked_eigenvalue(panel, a - da, b - db, crit.eigenvalue).growth_rate
        assert crit.gradient[i] == pytest.approx((up - down) / (2 * eps), rel=1e-5)


def test_sampled_growth_rate_and_frequency_are_log_z_over_h(panel):
    h = 5e-4
    crit = critical_eigenvalue(panel, -466.0, 0.0, SampledLoop(h))
    z = eigenvalues(panel, -466.0, 0.0, SampledLoop(h))
    top = z[np.argmax(np.abs(z))]
    assert crit.growth_rate == pytest.approx(math.log(abs(top)) / h, abs=1e-7)
    assert crit.frequency == pytest.approx(abs(cmath.phase(top)) / h, rel=1e-9)
    assert crit.frequency == pytest.approx(31.4, abs=0.3)  # the flutter pair, not a stiff mode


def test_eigenvalues_are_sorted_most_unstable_first(two_dof):
    ev = eigenvalues(two_dof, -3.5, 1.0)
    assert np.all(np.diff(ev.real) <= 1e-12)
