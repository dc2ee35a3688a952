"""A plan of (station, kind, b) entries run against the ROS-free loop (``run_plan``).

The loop moves its collocated pair where the controller's answer names, as the
plant node does; every point must be the boundary of the station it was
measured at (exact eigenvalues of that station's sampled loop).
"""
from __future__ import annotations

import numpy as np
import pytest
from threadpoolctl import threadpool_limits

from bifmorph_nodes.core.analysis.boundary import hopf_point, pitchfork_point
from bifmorph_nodes.core.analysis.stability import SampledLoop
from bifmorph_nodes.core.interrogation.plan import (
    PlanRunner,
    StationBoundaryFound,
    StationGains,
    leg_config,
    plan_legs,
)
from bifmorph_nodes.core.interrogation.run import run_plan
from bifmorph_nodes.core.loop.controller import FeedbackController
from bifmorph_nodes.core.loop.feedback import FeedbackLaw
from bifmorph_nodes.core.loop.simulation import SampledLoopSimulation
from bifmorph_nodes.core.models.panel import PanelModel, PanelParameters
from bifmorph_nodes.core.models.stations import station_plant
from bifmorph_nodes.core.validation import ParameterError

H = 0.001
#: Coarse sweep tolerance (the fallback step's floor is 1 %): the test stays a few seconds.
TOLERANCE = 8e-3
#: The pitchfork leg starts below x = 1/4's divergence (+57.45, issue 15) but not at the
#: default 20, which is set below x = 1/2's (+30.42): three probes fewer.
PITCHFORK_START = 48.0


def test_a_two_station_plan_finds_each_stations_own_boundary():
    legs = plan_legs([0.0, 0.0], [0.5, 0.25], ["hopf", "pitchfork"], [TOLERANCE])
    plan = PlanRunner(legs, lambda leg: leg_config(leg, H, pitchfork_a_start=PITCHFORK_START))
    simulation = SampledLoopSimulation(PanelModel(PanelParameters()), FeedbackLaw(), H,
                                       enabled=False)
    # one BLAS thread: the mode fits' SVDs cost 10x more threaded on a loaded machine
    with threadpool_limits(limits=1):
        events = run_plan(plan, simulation, max_time=2000.0)
    found = [e for e in events if isinstance(e, StationBoundaryFound)]
    assert [(f.station, f.kind) for f in found] == [(0.5, "hopf"), (0.25, "pitchfork")]
    loop = SampledLoop(H, hold="integrator")
    exact = [hopf_point(station_plant(PanelParameters(), 0.5), 0.0, loop).a,
             pitchfork_point(station_plant(PanelParameters(), 0.25), 0.0, loop).a]
    for point, a in zip(found, exact, strict=True):
        assert abs(point.point.a - a) <= 1.5 * TOLERANCE * abs(a)
    # the pitchfork at x = 1/4 (+57.45, issue 15) is not the one at x = 1/2 (+30.42)
    assert exact[1] == pytest.approx(57.45, rel=1e-3)
    assert simulation.station == 0.25 and plan.phase == "done"
    # every gains event closes the loop at its leg's station
    assert {e.station for e in events if isinstance(e, StationGains)} == {0.5, 0.25}


def test_a_move_keeps_the_panel_state_and_answers_with_zero_force():
    simulation = SampledLoopSimulation(PanelModel(PanelParameters()), FeedbackLaw(a=-100.0), H)
    state = np.linspace(-1e-3, 1e-3, simulation.state.size)
    simulation.reset(state)
    simulation.set_gains(FeedbackLaw(a=-100.0), station=0.25)
    y1, y2 = simulation.read()
    assert simulation.advance(y1, y2) == 0.0  # read at 0.5, closed at 0.25: moving
    assert simulation.station == 0.25 and simulation.step_count == 1
    # the free panel advanced one period from the state it had (no force)
    free = SampledLoopSimulation(station_plant(PanelParameters(), 0.25), FeedbackLaw(), H,
                                 enabled=False)
    free.reset(state)
    free.advance(*free.read())
    np.testing.assert_allclose(simulation.state, free.state, rtol=1e-12, atol=1e-18)
    # from now on the sensor reads at 0.25 and the loop closes there
    reference = FeedbackController(FeedbackLaw(a=-100.0))
    y1, y2 = simulation.read()
    assert simulation.advance(y1, y2) == reference.answer(1, y1, y2).force != 0.0


def test_run_plan_wants_a_plan_runner():
    simulation = SampledLoopSimulation(PanelModel(PanelParameters()), FeedbackLaw(), H)
    with pytest.raises(ParameterError, match="plan must be a PlanRunner"):
        run_plan(object(), simulation, max_time=1.0)
