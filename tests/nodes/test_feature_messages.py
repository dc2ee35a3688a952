"""A BoundaryPoint message's post-bifurcation features reach the damage map's observation."""
from __future__ import annotations

import math

from bifmorph_msgs.msg import BoundaryPoint
from bifmorph_nodes.ros.conversions import station_observation_from_msg

FIELDS = dict(a=-420.0, b=0.0, a_lower=-420.2, a_upper=-419.8, confidence_level=0.95)


def test_a_jumped_hopf_point_carries_its_amplitude_and_frequency():
    msg = BoundaryPoint(**FIELDS, amplitude=0.0654, frequency=31.7, subcritical=True)
    observation = station_observation_from_msg(msg)
    assert (observation.amplitude, observation.frequency) == (0.0654, 31.7)


def test_a_point_without_a_jump_or_with_the_defaults_has_none():
    waited = station_observation_from_msg(
        BoundaryPoint(**FIELDS, amplitude=0.004, frequency=31.7, subcritical=False))
    assert math.isnan(waited.amplitude) and waited.frequency == 31.7
    default = station_observation_from_msg(BoundaryPoint(**FIELDS))
    assert math.isnan(default.amplitude) and math.isnan(default.frequency)
