"""Hopf and pitchfork points and their continuation (core.boundary).

Independent references: the paper's closed forms Eq. (6) and Eq. (7) typed in
from the text, the point (a, b) = (-3, 1) on the healthy 2-DOF Hopf boundary
(Section 3), the SDOF pitchfork at a = k (Section 2.1), the paper's panel
Hopf point a = -468.7 and its 9.7 % shift (Section 4.2), and the sampled-loop
shifts measured with an independent eigenvalue code (NOTES.md).
"""
from __future__ import annotations

import numpy as np
import pytest

from bifmorph_nodes.core.analysis.boundary import (
    BoundaryPoint,
    first_instability,
    hopf_point,
    pitchfork_point,
)
from bifmorph_nodes.core.analysis.continuation import continue_boundary
from bifmorph_nodes.core.analysis.stability import (
    ContinuousLoop,
    SampledLoop,
    closed_loop_matrix,
    critical_eigenvalue,
    eigenvalues,
)
from bifmorph_nodes.core.models.panel import PanelModel, PanelParameters, section_damage
from bifmorph_nodes.core.models.sdof import SdofModel, SdofParameters
from bifmorph_nodes.core.models.two_dof import TwoDofModel, TwoDofParameters
from bifmorph_nodes.core.validation import ConvergenceError, ParameterError

#: The paper's healthy panel Hopf point at b = 0 (Section 4.2).
PAPER_PANEL_HOPF = -468.7


def eq7_roots(b, m1=1.0, m2=1.0, k1=1.0, k2=1.0, c1=1.0, c2=1.0):
    """Both roots in ``a`` of the paper's Eq. (7) (phi is linear in a)."""
    den = m1 * c2 + m2 * c1 + m2 * c2
    q = (c1 + c2) * b - k1 * c2 - k2 * c1            # phi = (c2 a + q) / den
    p = (m1 * b - m2 * k1 - (m1 + m2) * k2 - c1 * c2) / (m1 * m2)
    # phi^2 - p phi - (k2 a + (k1 + k2) b - k1 k2) / (m1 m2) = 0 with a = (den phi - q) / c2
    coefficients = [1.0, -p - k2 * den / (c2 * m1 * m2),
                    -(-k2 * q / c2 + (k1 + k2) * b - k1 * k2) / (m1 * m2)]
    return [(den * phi.real - q) / c2 for phi in np.roots(coefficients) if abs(phi.imag) < 1e-12]


def eq6_a(b, k1=1.0, k2=1.0):
    """The paper's Eq. (6): -(k1 + k2)(b - k2) - k2 (a + k2) = 0 solved for a."""
    return -(k1 + k2) * (b - k2) / k2 - k2


@pytest.fixture(scope="module")
def panel():
    return PanelModel()


@pytest.fixture(scope="module")
def panel_hopf(panel):
    return hopf_point(panel, 0.0)


# -- 2-DOF against the paper's closed forms -------------------------------------------------------

def test_two_dof_hopf_continuation_follows_eq7_through_the_papers_point():
    points = continue_boundary(TwoDofModel(), b_range=(-3.0, 1.5))
    assert len(points) >= 5 and points[0].b == -3.0 and points[-1].b == 1.5
    for point in points:
        assert point.kind == "hopf" and point.status == "converged"
        nearest = min(eq7_roots(point.b), key=lambda a: abs(a - point.a))
        assert point.a == pytest.approx(nearest, abs=1e-6)
    dense = continue_boundary(TwoDofModel(), b_range=(-3.0, 1.5), max_step=0.05)
    assert len(dense) > 2 * len(points)
    (paper_point,) = continue_boundary(TwoDofModel(), b_values=[-3.0, 1.0])[1:]
    assert paper_point.a == pytest.approx(-3.0, abs=1e-6)  # Section 3: (-3, 1) is on it
    lam = eigenvalues(TwoDofModel(), -3.0, 1.0)
    assert np.min(np.abs(lam - 1j * paper_point.frequency)) < 1e-6


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_two_dof_hopf_matches_eq7_at_random_parameters(seed):
    rng = np.random.default_rng(seed)
    values = dict(zip(("m1", "m2", "k1", "k2", "c1", "c2"), rng.uniform(0.5, 2.0, 6),
                      strict=True))
    plant = TwoDofModel(TwoDofParameters(**values))
    points = continue_boundary(plant, b_values=[-2.0, -1.0, 0.0])
    for point in points:
        nearest = min(eq7_roots(point.b, **values), key=lambda a: abs(a - point.a))
        assert point.a == pytest.approx(nearest, abs=1e-6)
        assert abs(critical_eigenvalue(plant, point.a, point.b).growth_rate) < 1e-9


def test_two_dof_pitchfork_is_eq6_and_continuation_agrees():
    plant = TwoDofModel(TwoDofParameters(k1=0.9, k2=0.8))
    for b in (-2.0, 0.0, 0.3):
        point = pitchfork_point(plant, b)
        assert point.kind == "pitchfork" and point.frequency == 0.0
        assert point.a == pytest.approx(eq6_a(b, k1=0.9, k2=0.8), abs=1e-12)
        assert point.unstable_change == 1
    for point in continue_boundary(plant, b_range=(-2.0, 0.3), kind="pitchfork"):
        assert point.a == pytest.approx(eq6_a(point.b, k1=0.9, k2=0.8), abs=1e-7)


def test_sdof_pitchfork_is_at_a_equal_k():
    plant = SdofModel(SdofParameters(m=2.0, c=0.7, k=2.5))
    assert pitchfork_point(plant, 0.0).a == pytest.approx(2.5, rel=1e-12)
    scanned = first_instability(plant, 0.0, direction=1)  # scan + Newton, not the formula
    assert scanned.kind == "pitchfork" and scanned.a == pytest.approx(2.5, abs=1e-6)


# -- the panel ---------------------------------------------------------------------------------

def test_panel_healthy_hopf_matches_the_paper(panel_hopf):
    assert panel_hopf.kind == "hopf" and panel_hopf.status == "converged"
    assert panel_hopf.a == pytest.approx(PAPER_PANEL_HOPF, rel=5e-3)
    assert panel_hopf.frequency == pytest.approx(31.7, abs=0.2)  # NOTES.md
    lo, hi = panel_hopf.interval
    assert lo <= panel_hopf.a <= hi and panel_hopf.precision == pytest.approx(hi - lo)
    assert panel_hopf.precision < 1e-4
    assert panel_hopf.unstable_change == 2


@pytest.mark.parametrize("location, low, high", [(0.5, 0.09, 0.11), (0.25, 0.0, 0.01)])
def test_panel_damage_moves_the_hopf_point_as_in_the_paper(panel_hopf, location, low, high):
    damaged = PanelModel(PanelParameters().with_damage(section_damage(location, 0.10)))
    shift = abs(hopf_point(damaged, 0.0).a / panel_hopf.a - 1.0)
    assert low <= shift < high  # paper: 9.7 % at x = 1/2, indistinguishable at x = 1/4


def test_sampled_boundary_converges_to_the_continuous_one(panel, panel_hopf):
    coarse = first_instability(panel, 0.0, SampledLoop(0.01))
    assert coarse.a == pytest.approx(-103.4, rel=0.01)
    # the first instability of that loop is an aliased stiff mode, not the flutter pair
    assert abs(coarse.frequency - panel_hopf.frequency) > 20.0
    shifts = [1.0 - hopf_point(panel, 0.0, SampledLoop(h), a_bracket=(-470.0, -300.0)).a
              / panel_hopf.a for h in (0.002, 0.001, 0.0005)]
    assert shifts == sorted(shifts, reverse=True)
    assert shifts[1] == pytest.approx(0.0133, abs=0.0015)
    assert shifts[2] == pytest.approx(0.0037, abs=0.0005)


def test_one_sample_of_latency_destabilizes_further(panel):
    h = 0.0005
    zoh = hopf_point(panel, 0.0, SampledLoop(h))
    late = hopf_point(panel, 0.0, SampledLoop(h, latency=1))
    shift = 1.0 - late.a / zoh.a
    assert 0.025 < shift < 0.035  # measured: -466.09 -> -452.20 (3.0 % toward a = 0)
    assert late.frequency < zoh.frequency


def test_panel_pitchfork_formula_agrees_with_the_scan_and_sampling_keeps_it(panel):
    exact = pitchfork_point(panel, 0.0)
    scanned = first_instability(panel, 0.0, direction=1)
    assert scanned.kind == "pitchfork" and scanned.a == pytest.approx(exact.a, abs=1e-4)
    assert pitchfork_point(panel, 0.0, SampledLoop(0.001)).a == pytest.approx(exact.a, rel=1e-9)
    with pytest.raises(ConvergenceError, match="pitchfork"):
        hopf_point(panel, 0.0, direction=1)


def test_panel_continuation_is_on_the_boundary_and_agrees_with_hopf_point(panel):
    for loop in (ContinuousLoop(), SampledLoop(0.0005)):
        points = continue_boundary(panel, loop, b_range=(-20.0, 10.0))
        assert points[0].b == -20.0 and points[-1].b == 10.0
        assert np.all(np.diff([p.b for p in points]) > 0)  # no turn in this range
        for point in points:
            crit = critical_eigenvalue(panel, point.a, point.b, loop)
            assert abs(crit.growth_rate) < 1e-6 and point.status == "converged"
            assert point.frequency == pytest.approx(crit.frequency, rel=1e-6)
        direct = hopf_point(panel, -20.0, loop)
        assert points[0].a == pytest.approx(direct.a, abs=1e-4)
        (at_zero,) = continue_boundary(panel, loop, b_values=[-20.0, 0.0])[1:]
        assert at_zero.a == pytest.approx(hopf_point(panel, 0.0, loop).a, abs=1e-4)


def test_panel_continuation_turns_round_the_top_of_the_flutter_tongue(panel):
    # the destabilizing branch rises to b ~ 17.3 and turns into a restabilizing one
    points = continue_boundary(panel, b_range=(-30.0, 18.0))
    b = np.array([p.b for p in points])
    assert 17.0 < b.max() < 18.0 and points[-1].b == -30.0
    turn = int(np.argmax(b))
    assert all(p.unstable_change == 2 for p in points[:turn - 1])
    assert all(p.unstable_change == -2 for p in points[turn + 1:])
    assert points[-1].a < points[0].a - 500  # the far side of the tongue


# -- records and arguments -------------------------------------------------------------------------

def test_bracketed_hopf_point_and_bad_brackets(panel, panel_hopf):
    point = hopf_point(panel, 0.0, a_bracket=(-500.0, -400.0))
    assert point.a == pytest.approx(panel_hopf.a, abs=1e-4)
    with pytest.raises(ParameterError, match="a_bracket"):
        hopf_point(panel, 0.0, a_bracket=(-450.0, -400.0))


@pytest.mark.parametrize("kwargs, name", [
    (dict(b_range=(10.0, -10.0)), "b_range"), (dict(b_range=(0.0, 1.0), kind="fold"), "kind"),
    (dict(b_range=(0.0, 1.0), direction=0), "direction"),
    (dict(b_range=(0.0, 1.0), b_values=[0.0]), "b_range and b_values"),
    (dict(b_values=[1.0, 0.0]), "b_values"), (dict(b_range=(0.0, 1.0), step=-1), "step"),
])
def test_continuation_rejects_bad_arguments_by_name(kwargs, name):
    with pytest.raises(ParameterError, match=name):
        continue_boundary(TwoDofModel(), **kwargs)


def test_origin_already_unstable_is_a_convergence_error_unless_started_inside():
    with pytest.raises(ConvergenceError, match="already unstable"):
        hopf_point(TwoDofModel(), 1.0)  # (a, b) = (0, 1) is past the pitchfork line
    inside = hopf_point(TwoDofModel(), 1.0, a_start=-2.0)  # stable for -3 < a < -1 at b = 1
    assert inside.a == pytest.approx(-3.0, abs=1e-6) and inside.frequency == pytest.approx(1.0)
    assert first_instability(TwoDofModel(), 1.0, a_start=-2.0, direction=1).a == \
        pytest.approx(eq6_a(1.0), abs=1e-6)


@pytest.mark.parametrize("field, value", [("kind", "saddle"), ("status", "ok"),
                                          ("interval", (1.0, 0.0)), ("frequency", -1.0),
                                          ("unstable_change", 1.5), ("loop", "continuous")])
def test_boundary_point_validates_itself(field, value):
    fields = dict(kind="hopf", a=-3.0, b=1.0, frequency=1.0, interval=(-3.1, -2.9),
                  precision=0.2, status="converged", loop=ContinuousLoop(), unstable_change=2)
    fields[field] = value
    with pytest.raises(ParameterError, match=field):
        BoundaryPoint(**fields)


def test_hopf_point_where_a_weakly_damped_aliased_mode_is_critical_before_the_onset():
    """10 % loss at x = 0.3, b = -3, h = 0.0005: on the stable side the least damped
    eigenvalue is an aliased stiff mode (growth rate ~-0.01, omega ~5650) that the gains
    hardly move, so the spectral abscissa is flat up to the flutter crossing. The solve
    must still close the bracket on the flutter mode; checked against bisection on the
    sign of the largest growth rate of the full spectrum."""
    plant = PanelModel(PanelParameters(damage=(section_damage(0.3, 0.1),)))
    loop = SampledLoop(0.0005, hold="integrator")
    point = hopf_point(plant, -3.0, loop)
    assert point.status == "converged"
    assert 20.0 < point.frequency < 40.0

    def unstable(a):
        z = np.linalg.eigvals(closed_loop_matrix(plant, a, -3.0, loop))
        return np.abs(z).max() > 1.0

    lo, hi = -430.0, -450.0
    assert not unstable(lo) and unstable(hi)
    while abs(hi - lo) > 1e-4:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if unstable(mid) else (mid, hi)
    assert point.a == pytest.approx(0.5 * (lo + hi), abs=2e-4)
