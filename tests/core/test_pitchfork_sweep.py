"""The pitchfork sweep and the real-mode fit it rests on, against exact eigenvalues.

A station at x = 1/4 (b = 0, h = 0.0005) has no flutter Hopf point; its loop
diverges at a* = 57.445, where a real eigenvalue of the sampled map crosses
z = 1 (``pitchfork_point``, exact: the static gain). The real-mode fit of a
kicked response must give that eigenvalue's growth rate on both sides, and the
sweep, with the scheduler node's pitchfork settings and driven against the
simulated plant (the plant node's integrator, stretching included), must
bracket a* within its tolerance.
"""
from __future__ import annotations

import numpy as np
import pytest

from bifmorph_nodes.core.analysis.boundary import pitchfork_point
from bifmorph_nodes.core.analysis.onset import estimate_modes
from bifmorph_nodes.core.analysis.stability import SampledLoop, eigenvalues
from bifmorph_nodes.core.interrogation import (
    BoundaryFound,
    SweepConfig,
    run_sweep,
    sampled_sweep_config,
)
from bifmorph_nodes.core.interrogation.pitchfork import PitchforkSweep
from bifmorph_nodes.core.loop.feedback import FeedbackLaw
from bifmorph_nodes.core.loop.simulation import SampledLoopSimulation
from bifmorph_nodes.core.models.panel import PanelModel, PanelParameters
from bifmorph_nodes.core.validation import ParameterError

H = 0.0005
STATION = 0.25
PANEL = PanelModel(PanelParameters(sensor_location=STATION, actuator_location=STATION))
#: The scheduler node's pitchfork settings (nodes/scheduler.py): linear feedback from
#: a = 20 in steps of 4, kicks of 0.1; the other fields at their defaults.
CONFIG = dict(b_values=(0.0,), a_start=20.0, a_step=4.0, ramp_step=0.466, beta=0.0,
              gamma=0.0, kick_force=0.1)
TOLERANCE = SweepConfig().tolerance


@pytest.fixture(scope="module")
def divergence() -> float:
    return pitchfork_point(PANEL, 0.0, SampledLoop(H, hold="zoh")).a


def exact_real_growth_rate(a: float) -> float:
    s = np.log(eigenvalues(PANEL, a, 0.0, SampledLoop(H, hold="zoh")).astype(complex)) / H
    return float(max(v.real for v in s if abs(v.imag) < 1e-9))


@pytest.mark.parametrize("fraction", [0.999, 1.001])
def test_the_real_mode_fit_gives_the_exact_growth_rate_across_the_divergence(
        divergence, fraction):
    a = divergence * fraction
    simulation = SampledLoopSimulation(PANEL, FeedbackLaw(a=a), H, hold="zoh")
    simulation.set_gains(FeedbackLaw(a=a), kick_force=0.1, kick_samples=20)
    record = simulation.run(round(5.0 / H))[round(1.0 / H):]
    t = np.arange(record.shape[0]) * H
    (top, *_) = estimate_modes(t, record[:, :2], count=2, real=True, bootstrap=0)
    exact = exact_real_growth_rate(a)
    assert abs(exact) > 0.05  # -0.075 and +0.065: the sign is what the sweep needs
    assert top.frequency == 0.0
    assert abs(top.growth_rate - exact) < 2e-3, (top.growth_rate, exact)


def test_the_sweep_brackets_the_divergence_within_its_tolerance(divergence):
    sweep = PitchforkSweep(sampled_sweep_config(H, **CONFIG))
    simulation = SampledLoopSimulation(PANEL, FeedbackLaw(a=0.0), H, hold="integrator",
                                       enabled=False)
    events = run_sweep(sweep, simulation, max_time=300.0)
    (point,) = [e.point for e in events if isinstance(e, BoundaryFound)]
    assert sweep.phase == "done"
    assert point.a_lower <= divergence <= point.a_upper
    assert point.a_upper - point.a_lower <= TOLERANCE * point.a_upper
    assert abs(point.a - divergence) <= TOLERANCE * divergence
    assert point.frequency == 0.0 and not point.subcritical and point.confirmed


def test_a_subcritical_design_is_refused_by_name():
    with pytest.raises(ParameterError, match="beta must be >= 0 for the pitchfork sweep"):
        PitchforkSweep(SweepConfig(**{**CONFIG, "beta": -1e4}))
