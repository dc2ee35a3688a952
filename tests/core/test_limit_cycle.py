"""The limit cycle past a Hopf point (core.analysis.limit_cycle) against independent numbers.

- the amplitude on the continuous loop against ``criticality.limit_cycle_amplitude``
  (its own integrator driver and settling rule) and on the sampled loop against
  :class:`SampledLoopSimulation` (the controller node's per-sample logic);
- the onset frequency against a modal fit (``onset.estimate_modes``) of the
  simulated growth just past the point;
- the peak refinement and the sweep's reading rule on closed-form signals.

A coarse panel (m = 20) keeps the file fast; the physics is the same.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from bifmorph_nodes.core.analysis.boundary import hopf_point
from bifmorph_nodes.core.analysis.criticality import DEFAULT_LAW, limit_cycle_amplitude
from bifmorph_nodes.core.analysis.limit_cycle import (
    CYCLE_KICK,
    CYCLE_OFFSET,
    cycle_past,
    refined_peak,
    sweep_reading,
)
from bifmorph_nodes.core.analysis.onset import estimate_modes
from bifmorph_nodes.core.analysis.stability import SampledLoop
from bifmorph_nodes.core.loop.simulation import SampledLoopSimulation
from bifmorph_nodes.core.models.panel import PanelModel, PanelParameters, section_damage
from bifmorph_nodes.core.validation import ConvergenceError, ParameterError

SECTIONS = 20
#: The nodes' sampled loop (at h = 0.002 the coarse panel's first Hopf point is a
#: spillover mode at omega = 87, not the flutter mode).
LOOP = SampledLoop(0.0005, hold="integrator")
#: Time of the controller-loop comparison (the jump under way; the controller's
#: per-sample Python costs ~1 ms a sample).
COMPARISON_TIME = 3.0


@pytest.fixture(scope="module")
def plant():
    return PanelModel(PanelParameters(sections=SECTIONS))


@pytest.fixture(scope="module")
def continuous(plant):
    point = hopf_point(plant, 0.0)
    return point, cycle_past(plant, point)


@pytest.fixture(scope="module")
def sampled(plant):
    point = hopf_point(plant, 0.0, LOOP)
    return point, cycle_past(plant, point)


def test_continuous_cycle_matches_the_criticality_simulation(plant, continuous):
    point, cycle = continuous
    assert cycle.settled and cycle.a == pytest.approx(point.a * (1 + CYCLE_OFFSET))
    reference = limit_cycle_amplitude(plant, DEFAULT_LAW.with_gains(a=cycle.a, b=0.0),
                                      kick=CYCLE_KICK, settle_tolerance=1e-4)
    assert reference.outcome == "cycle"
    # its peak is sampled 40 times a period: (2 pi / 40)^2 / 8 = 0.3 % low at worst
    assert cycle.amplitude == pytest.approx(reference.amplitude, rel=4e-3)
    assert cycle.amplitude >= reference.amplitude * (1 - 1e-4)
    assert cycle.frequency == pytest.approx(reference.frequency, rel=1e-3)
    # the saturated design: |f| <= 30 at a ~ -470 bounds |w| near 30 / 470 = 0.064
    assert 0.03 < cycle.amplitude < 0.1


def test_sampled_cycle_matches_the_controller_loop(plant, sampled):
    point, cycle = sampled
    assert cycle.settled
    early = cycle_past(plant, point, max_time=COMPARISON_TIME)
    simulation = SampledLoopSimulation(plant, DEFAULT_LAW.with_gains(a=cycle.a, b=0.0),
                                       LOOP.period)
    simulation.reset(plant.first_mode_state(CYCLE_KICK))
    record = simulation.run(round(early.time / LOOP.period))
    period = round(2 * math.pi / point.frequency / LOOP.period)
    window = record[-10 * period:, 0]
    assert refined_peak(window) == pytest.approx(early.history[-1], rel=1e-6)
    # the portrait: one more period of the settled cycle, its velocity the derivative of w
    assert np.abs(cycle.displacement).max() == pytest.approx(cycle.amplitude, rel=2e-3)
    central = (cycle.displacement[2:] - cycle.displacement[:-2]) / (2 * LOOP.period)
    np.testing.assert_allclose(cycle.velocity[1:-1], central,
                               atol=0.01 * np.abs(cycle.velocity).max())
    # over the cycle's own period it closes to within a sample (omega h = 0.016)
    gap = np.hypot(cycle.displacement[-1] - cycle.displacement[0],
                   (cycle.velocity[-1] - cycle.velocity[0]) / cycle.frequency)
    assert gap < 0.02 * cycle.amplitude


def test_onset_frequency_is_the_frequency_the_simulation_grows_with(plant, continuous):
    from bifmorph_nodes.core.loop.integrator import ClosedLoopIntegrator

    point, _ = continuous
    linear = DEFAULT_LAW.with_gains(a=point.a * 1.001, b=0.0, beta=0.0, force_limit=math.inf)
    solver = ClosedLoopIntegrator(plant, linear, 0.002, plant.first_mode_state(1e-4))
    record = []
    for _ in range(2500):  # 5 time units
        solver.advance(1)
        record.append(solver.outputs())
    record = np.array(record[500:])
    modes = estimate_modes(np.arange(len(record)) * 0.002, record, 2)
    growing = max(modes, key=lambda m: m.growth_rate)
    assert growing.frequency == pytest.approx(point.frequency, rel=2e-4)
    assert 0 < growing.growth_rate < 0.05


def test_cycle_frequency_lies_above_the_onset_frequency(sampled, continuous):
    # the stretching stiffens the panel on the cycle: a few % above the linear mode
    for point, cycle in (sampled, continuous):
        assert 1.0 < cycle.frequency / point.frequency < 1.05


def test_node_damage_raises_the_amplitude_much_more_than_damage_off_the_node(plant, continuous):
    _, healthy = continuous
    changes = {}
    for x in (0.25, 0.5):
        damaged = PanelModel(PanelParameters(sections=SECTIONS,
                                             damage=(section_damage(x, 0.1, SECTIONS),)))
        changes[x] = cycle_past(damaged, hopf_point(damaged, 0.0)).amplitude / \
            healthy.amplitude - 1
    # saturation bounds the force: the cycle amplitude scales like 1 / |a_c|, and 10 % at the
    # station's node moves a_c by ~10 %; off the node a_c hardly moves
    assert 0.05 < changes[0.5] < 0.15
    assert abs(changes[0.25]) < 0.2 * changes[0.5]


def test_refined_peak_of_a_sampled_sine_is_exact_to_fourth_order():
    dt, omega = 0.01, 31.7
    for phase in np.linspace(0.0, 1.0, 7):
        samples = 0.065 * np.sin(omega * np.arange(200) * dt + phase)
        assert refined_peak(samples) == pytest.approx(0.065, rel=(omega * dt) ** 4)


def test_sweep_reading_takes_the_first_three_peaks_within_two_percent():
    block = 10
    peaks = [0.001, 0.03, 0.07, 0.069, 0.0685, 0.066, 0.0655]
    record = np.concatenate([np.r_[np.zeros(block - 1), p] for p in peaks])
    assert sweep_reading(record, block) == pytest.approx(0.0685)
    assert math.isnan(sweep_reading(np.full(50, 0.01), block))  # never past the jump


def test_no_cycle_where_the_loop_is_stable_and_it_says_so(plant, continuous):
    point, _ = continuous
    with pytest.raises(ConvergenceError, match="decayed"):
        # a "point" at half the onset's gain: 1 % past it the origin is stable
        cycle_past(plant, replace(point, a=0.5 * point.a))


def test_bad_arguments_name_the_parameter(plant, continuous):
    point, _ = continuous
    with pytest.raises(ParameterError, match="offset"):
        cycle_past(plant, point, offset=0.0)
    with pytest.raises(ParameterError, match="Hopf"):
        cycle_past(plant, "not a point")
