"""Stations, the first boundary of either kind, and its damage sensitivities.

Independent references: the paper's Eq. (6)/(7) 2-DOF closed forms (pitchfork
at a = 1 for b = 0; Hopf where Eq. (7) has its root), the divergence points
and shifts measured with an independent eigen code (NOTES.md, issue 15:
station 1/4 pitchfork a = +57.4454 at b = 0, moved -9.1 % by 10 % at 1/4 and
+0.4 % by 10 % at 1/2; station 1/2 divergence a = +30.4242, -9.4 % for 10 %
there), and finite differences of the re-solved boundary.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from bifmorph_nodes.core.analysis.boundary import BoundaryPoint, first_instability, pitchfork_point
from bifmorph_nodes.core.analysis.stability import CONTINUOUS, SampledLoop
from bifmorph_nodes.core.analysis.station_boundary import (
    boundary_sensitivities,
    first_boundary,
    level_sensitivities,
    predicted_boundary,
)
from bifmorph_nodes.core.models.panel import PanelModel, PanelParameters, section_damage
from bifmorph_nodes.core.models.stations import (
    DEFAULT_STATIONS,
    Station,
    station_of,
    station_parameters,
    station_plant,
)
from bifmorph_nodes.core.models.two_dof import TwoDofModel
from bifmorph_nodes.core.validation import ConvergenceError, ParameterError

#: The loop the ROS plant runs by default (DESIGN.md).
NODE_LOOP = SampledLoop(0.0005, hold="integrator")
#: NOTES.md: divergence points at b = 0, m = 80.
PITCHFORK_QUARTER = 57.4454
PITCHFORK_HALF = 30.4242


@pytest.fixture(scope="module")
def quarter():
    return station_plant(PanelParameters(), 0.25)


def node(x, sections=80):
    return round(x * sections) - 1


# -- stations ---------------------------------------------------------------------------

@pytest.mark.parametrize("bad", [0.0, 1.0, 1.5, -0.2, float("nan"), "0.5", True])
def test_station_rejects_positions_outside_the_panel(bad):
    with pytest.raises(ParameterError, match="station position"):
        Station(bad)


def test_station_grid_and_plant():
    assert DEFAULT_STATIONS == (Station(0.5),)
    assert Station(0.25).node_index(80) == 19
    assert Station(0.3).node_index(80) == 23          # 24/80 typed as a decimal
    assert Station(0.26).node_index(80) is None       # between nodes: interpolated
    params = station_parameters(PanelParameters(), Station(0.75))
    assert params.sensor_location == params.actuator_location == 0.75
    plant = station_plant(PanelParameters(sections=8), 0.375)
    assert station_of(plant) == 0.375
    assert station_of(PanelModel(PanelParameters(sensor_location=0.5,
                                                 actuator_location=0.25))) is None
    assert station_of(TwoDofModel()) is None
    with pytest.raises(ParameterError, match="params must be PanelParameters"):
        station_parameters(None, 0.5)


def test_boundary_point_station_is_validated():
    point = BoundaryPoint("pitchfork", 1.0, 0.0, 0.0, (1.0, 1.0), 0.0, "converged",
                          CONTINUOUS, 1, station=0.25)
    assert point.station == 0.25
    with pytest.raises(ParameterError, match="station must lie in"):
        replace(point, station=1.2)


# -- first boundary -----------------------------------------------------------------------

def test_first_boundary_two_dof_both_kinds():
    """2-DOF at b = 0: Eq. (6) pitchfork at a = 1 to the right, a Hopf to the left."""
    plant = TwoDofModel()
    right = first_boundary(plant, 0.0, direction=1)
    assert right.kind == "pitchfork" and right.station is None
    assert right.a == pytest.approx(1.0, rel=1e-9)  # Eq. (6): -(k1 + k2)(b - k2)/k2 - k2
    left = first_boundary(plant, 0.0, direction=-1)
    assert left.kind == "hopf" and left.a < 0
    # the Hopf of the plain scan, and a purely imaginary pair there
    assert left.a == pytest.approx(first_instability(plant, 0.0, direction=-1).a, rel=1e-6)
    ev = np.linalg.eigvals(plant.state_matrix() + np.outer(
        plant.input_matrix(), left.a * plant.output_matrix_state()[0]))
    assert np.min(np.abs(ev - 1j * left.frequency)) < 1e-5


def test_first_boundary_station_quarter_is_a_pitchfork(quarter):
    point = first_boundary(quarter, 0.0, NODE_LOOP, direction=1)
    assert point.kind == "pitchfork" and point.status == "converged"
    assert point.station == 0.25 and point.loop == NODE_LOOP
    assert point.a == pytest.approx(PITCHFORK_QUARTER, abs=2e-4)
    # just before it the origin is stable, just past it one real z has left the unit circle
    before = np.abs(np.linalg.eigvals(_closed(quarter, point.a * (1 - 1e-4)))).max()
    after = np.sort(np.abs(np.linalg.eigvals(_closed(quarter, point.a * (1 + 1e-4)))))[-2:]
    assert before < 1.0 and after[1] > 1.0 > after[0]


def _closed(plant, a, loop=NODE_LOOP):
    from bifmorph_nodes.core.analysis.stability import closed_loop_matrix
    return closed_loop_matrix(plant, a, 0.0, loop)


def test_first_boundary_rejects_a_bad_direction_and_an_unreachable_limit(quarter):
    with pytest.raises(ParameterError, match="direction"):
        first_boundary(quarter, 0.0, direction=0)
    with pytest.raises(ConvergenceError, match="no instability"):
        first_boundary(TwoDofModel(), 0.0, direction=1, a_limit=0.5)


# -- sensitivities ------------------------------------------------------------------------

def static_pitchfork(plant, b=0.0):
    """Eq. (4) at lambda = 0: ``L w + B (a y1 + b y2) = 0`` has a solution when
    ``1 + a g1 + b g2 = 0`` with ``g = C L^-1 B`` (sparse solve, no eigenvalues)."""
    from scipy.sparse.linalg import spsolve
    g = plant.output_matrix @ spsolve(plant.stiffness_operator.tocsc(), plant.input_vector)
    return -(1.0 + b * g[1]) / g[0]


def test_pitchfork_shifts_match_the_issue():
    """Nonlinear 10 % shifts (re-solved) and the linear prediction, both stations."""
    for x, a_ref, shifts in ((0.25, PITCHFORK_QUARTER, {0.25: -0.091, 0.5: 0.004}),
                             (0.5, PITCHFORK_HALF, {0.5: -0.094})):
        params = station_parameters(PanelParameters(), x)
        plant = PanelModel(params)
        point = replace(pitchfork_point(plant, 0.0, NODE_LOOP), station=x)
        assert point.a == pytest.approx(a_ref, abs=2e-4)
        assert point.a == pytest.approx(static_pitchfork(plant), rel=1e-9)
        slope = level_sensitivities(plant, point)
        for xd, expected in shifts.items():
            damaged = PanelModel(params.with_damage(section_damage(xd, 0.1)))
            shift = static_pitchfork(damaged) / point.a - 1
            assert shift == pytest.approx(expected, abs=0.0015)
            # first order: within 12 % of the shift (the 10 % step is not infinitesimal)
            assert 0.1 * slope[node(xd)] / point.a == pytest.approx(shift, rel=0.12)


@pytest.mark.parametrize("loop", [CONTINUOUS, NODE_LOOP], ids=["continuous", "sampled"])
def test_pitchfork_sensitivity_equals_finite_difference(quarter, loop):
    """The eigenvector route on each loop against a difference of the static solution."""
    point = pitchfork_point(quarter, 0.0, loop)
    slope = level_sensitivities(quarter, point)
    healthy = static_pitchfork(quarter)  # the loops' pitchforks agree to ~1e-9 relative only
    assert point.a == pytest.approx(healthy, rel=1e-8)
    level = 1e-5
    for x in (0.25, 0.4, 0.5, 0.8):
        damaged = PanelModel(quarter.params.with_damage(section_damage(x, level)))
        fd = (static_pitchfork(damaged) - healthy) / level
        assert slope[node(x)] == pytest.approx(fd, rel=1e-4, abs=1e-4)


def test_hopf_sensitivity_on_the_sampled_loop_equals_finite_difference():
    """A coarser panel (m = 40) keeps the three bracketed Hopf solves fast."""
    params = PanelParameters(sections=40)
    plant = PanelModel(params)
    loop = SampledLoop(0.001, hold="integrator")
    guess = first_instability(plant, 0.0, loop, direction=-1).a

    def hopf(p):
        return first_instability(p, 0.0, loop, a_bracket=(0.98 * guess, 1.03 * guess),
                                 tol=1e-9 * abs(guess))

    point = hopf(plant)
    assert point.kind == "hopf"
    slope = level_sensitivities(plant, point)
    level = 1e-4
    for x in (0.5, 0.25):
        damaged = PanelModel(params.with_damage(section_damage(x, level, sections=40)))
        fd = (hopf(damaged).a - point.a) / level
        assert slope[node(x, 40)] == pytest.approx(fd, rel=0.02, abs=0.05)


def test_boundary_sensitivities_refuse_other_kinds(quarter):
    fold = BoundaryPoint("fold", -400.0, 0.0, 30.0, (-401.0, -399.0), 2.0, "converged",
                         CONTINUOUS, 0)
    with pytest.raises(ParameterError, match="Hopf or pitchfork"):
        boundary_sensitivities(quarter, fold, np.eye(quarter.dof))


def test_predicted_boundary_of_one_observation():
    params = PanelParameters()
    point, slope = predicted_boundary(params, Station(0.25), 0.0, "pitchfork")
    assert point.kind == "pitchfork" and point.station == 0.25
    assert point.a == pytest.approx(PITCHFORK_QUARTER, abs=2e-4)
    np.testing.assert_allclose(slope, level_sensitivities(station_plant(params, 0.25), point),
                               rtol=1e-6, atol=1e-6 * np.abs(slope).max())
    coarse = PanelParameters(sections=40)
    hopf, slope = predicted_boundary(coarse, 0.5, 0.0, "hopf")
    assert hopf.kind == "hopf" and hopf.station == 0.5 and hopf.a < 0
    # damage on the station's node moves flutter by about its level (NOTES: -9.95 % for 10 %)
    assert -1.2 < slope[node(0.5, 40)] / hopf.a < -0.8
    with pytest.raises(ParameterError, match="kind"):
        predicted_boundary(params, 0.5, 0.0, "fold")
