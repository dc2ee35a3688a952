"""A planner's entry through the scheduler node's own leg settings, against exact numbers.

``bifmorph plan`` gives every entry its precision and the healthy ``a*``; the scheduler
approaches from 0.6 a* (:func:`core.interrogation.plan.expected_approach`). No ROS graph:
the node's configuration functions and the core sweep against the simulated plant.
"""
from __future__ import annotations

import pytest

from bifmorph_nodes.core.analysis.boundary import pitchfork_point
from bifmorph_nodes.core.analysis.stability import SampledLoop
from bifmorph_nodes.core.interrogation import BoundaryFound, run_sweep
from bifmorph_nodes.core.interrogation.pitchfork import PitchforkSweep
from bifmorph_nodes.core.loop.feedback import FeedbackLaw
from bifmorph_nodes.core.loop.simulation import SampledLoopSimulation
from bifmorph_nodes.core.models.panel import PanelModel, PanelParameters, section_damage
from bifmorph_nodes.nodes.scheduler import PARAMETERS, configured_legs, leg_config

H = 0.0005
STATION = 0.25


@pytest.fixture(scope="module")
def divergence() -> float:
    healthy = PanelModel(PanelParameters(sensor_location=STATION, actuator_location=STATION))
    return pitchfork_point(healthy, 0.0, SampledLoop(H, hold="zoh")).a


def test_a_planned_entry_finds_a_damaged_divergence_from_the_healthy_prediction(divergence):
    """A planner's entry (tolerance 2.5e-4, healthy a* expected) on a panel with 10 % loss
    at the station's node: the approach from 0.6 a* still starts stable (a* moves -9.1 %),
    and the point is the damaged loop's exact divergence within the entry's tolerance."""
    values = {spec.name: spec.default for spec in PARAMETERS}
    (leg,) = configured_legs([0.0], [STATION], ["pitchfork"], [2.5e-4], [divergence])
    config = leg_config(values, leg, H)
    assert config.a_start == pytest.approx(0.6 * divergence)
    assert config.tolerance == 2.5e-4
    damaged = PanelModel(PanelParameters(sensor_location=STATION, actuator_location=STATION,
                                         damage=(section_damage(STATION, 0.1),)))
    truth = pitchfork_point(damaged, 0.0).a
    assert truth == pytest.approx(divergence * (1 - 0.0915), rel=2e-3)  # issue 15: -9.1 %
    sweep = PitchforkSweep(config)
    simulation = SampledLoopSimulation(damaged, FeedbackLaw(a=0.0), H, hold="integrator",
                                       enabled=False)
    events = run_sweep(sweep, simulation, max_time=300.0)
    (point,) = [e.point for e in events if isinstance(e, BoundaryFound)]
    assert abs(point.a / truth - 1) <= 2.5e-4
    assert point.a_upper - point.a_lower <= 2.5e-4 * point.a_upper
    # the bracket itself may lie just past a* (measured: its stable end 2.3e-5 of a* past
    # it, where the real mode is not yet fitted and the probe counts as stable; README,
    # the damage map's open points), but within the tolerance
    assert point.a_lower - 2.5e-4 * truth <= truth <= point.a_upper + 2.5e-4 * truth
