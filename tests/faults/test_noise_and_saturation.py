"""Sensor noise up to 1 % of the limit-cycle amplitude, and a tighter actuator saturation.

ROS-free (the nodes run exactly this loop, ``core.loop.simulation``): the
located point must lie within 0.5 % of the sampled-loop Hopf point from the
eigenvalue analysis, or carry the explicit flag ``confirmed = False``.
"""
import functools

import pytest

from bifmorph_nodes.core.analysis.boundary import hopf_point
from bifmorph_nodes.core.analysis.stability import SampledLoop
from bifmorph_nodes.core.interrogation import BoundaryFound, SweepConfig, SweepScheduler, run_sweep
from bifmorph_nodes.core.loop.feedback import FeedbackLaw
from bifmorph_nodes.core.loop.simulation import SampledLoopSimulation
from bifmorph_nodes.core.models.panel import PanelModel, PanelParameters

H = 0.0005
#: 1 % of the design's limit-cycle amplitude (~0.064, README), as the plant's
#: ``sensor_noise`` parameter would add it to w and w'.
NOISE = 0.0006
#: A rig with sensor noise needs a rest threshold above the noise floor
#: (~3 sigma) and a probing kick whose response stands out of it.
NOISY_RIG = {"rest_amplitude": 0.005, "kick_force": 10.0}
ACCURACY = 0.005


@pytest.fixture(scope="module")
def panel():
    return PanelModel(PanelParameters(sections=40))


@functools.cache
def predicted_a() -> float:
    return hopf_point(PanelModel(PanelParameters(sections=40)), 0.0, SampledLoop(H)).a


def locate(panel, noise, **config):
    sim = SampledLoopSimulation(panel, FeedbackLaw(), H, sensor_noise=noise, seed=1, hold="zoh")
    scheduler = SweepScheduler(SweepConfig(b_values=(0.0,), **config))
    # 1 % noise: a bracket refuted by its confirmation (no jump) is ramped past once,
    # which takes the default design ~225 time units before it flags its point
    events = run_sweep(scheduler, sim, max_time=400.0)
    assert scheduler.phase == "done"
    (point,) = [e.point for e in events if isinstance(e, BoundaryFound)]
    return point


def test_saturation_alone_keeps_the_point_and_the_jump(panel):
    point = locate(panel, 0.0, force_limit=10.0)
    assert abs(point.a / predicted_a() - 1) < ACCURACY
    assert point.a_lower <= predicted_a() <= point.a_upper
    assert point.confirmed and point.subcritical
    assert point.amplitude < 0.064  # the tighter saturation bounds the cycle lower


@pytest.mark.parametrize("config", [NOISY_RIG, {**NOISY_RIG, "force_limit": 10.0}],
                         ids=["default-saturation", "force-limit-10"])
def test_one_percent_noise_gives_the_point_or_flags_it(panel, config):
    point = locate(panel, NOISE, **config)
    error = abs(point.a / predicted_a() - 1)
    assert error < ACCURACY or not point.confirmed, (error, point)


def test_one_percent_noise_with_the_default_design_finishes_and_flags_the_point(panel):
    # |w| never falls below the default rest_amplitude under this noise: the sweep
    # must recognise the noise floor, finish, and flag what it could not confirm
    point = locate(panel, NOISE)
    error = abs(point.a / predicted_a() - 1)
    assert error < ACCURACY or not point.confirmed, (error, point)


def test_an_unconfirmed_point_reaches_the_message():
    from bifmorph_nodes.core.interrogation import MeasuredBoundaryPoint
    from bifmorph_nodes.ros.conversions import measured_point_to_msg

    point = MeasuredBoundaryPoint(a=-460.0, b=0.0, a_lower=-461.0, a_upper=-459.0,
                                  confidence_level=0.95, frequency=31.0, amplitude=0.06,
                                  subcritical=True, confirmed=False, strategy="margin",
                                  probes=5, sim_time=20.0)
    msg = measured_point_to_msg(point, index=0, scenario="noisy", control_period=H,
                                sensor_location=0.5, actuator_location=0.5)
    assert msg.confirmed is False and msg.subcritical is True and msg.a == -460.0
