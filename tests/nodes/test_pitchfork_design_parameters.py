"""The scheduler node's per-leg pitchfork design (pitchfork_beta, pitchfork_gamma) and rest.

No ROS graph: the node's configuration functions. Default 0, 0: the linear
(supercritical) design; the subcritical design of the divergence at x = 1/4
(``subcritical_pitchfork_law``: beta > 0, the sign of the upward steps, gamma > 0)
reaches the leg's sweep; anything else is refused naming the node's parameter.
"""
from __future__ import annotations

import pytest

from bifmorph_nodes.core.interrogation.pitchfork import PitchforkSweep
from bifmorph_nodes.core.validation import ParameterError
from bifmorph_nodes.nodes.scheduler import PARAMETERS, _config, leg_config

H = 0.0005
#: The subcritical design of the b = 0 divergence at x = 1/4 (m = 80), rounded.
SUBCRITICAL = {"pitchfork_beta": 2029.0, "pitchfork_gamma": 1.503e6}


def _values(**changes):
    values = {spec.name: spec.default for spec in PARAMETERS}
    return {**values, "b_values": [-2.0, 0.0], "stations": [0.5, 0.25],
            "kinds": ["hopf", "pitchfork"], **changes}


def _pitchfork_sweep(values) -> PitchforkSweep:
    (_, leg) = _config(values)["legs"]
    return PitchforkSweep(leg_config(values, leg, H))


def test_the_default_is_the_linear_design_and_the_hopf_leg_keeps_its_own():
    values = _values()
    sweep = _pitchfork_sweep(values)
    assert not sweep.subcritical and (sweep.config.beta, sweep.config.gamma) == (0.0, 0.0)
    (hopf, _) = _config(values)["legs"]
    assert leg_config(values, hopf, H).beta == values["beta"]


def test_the_subcritical_design_reaches_the_pitchfork_leg():
    sweep = _pitchfork_sweep(_values(**SUBCRITICAL))
    assert sweep.subcritical
    assert (sweep.config.beta, sweep.config.gamma) == tuple(SUBCRITICAL.values())


@pytest.mark.parametrize("changes,name", [
    ({"pitchfork_beta": -1e4}, "pitchfork_beta must be 0"),
    ({"pitchfork_beta": 2029.0}, "pitchfork_gamma must be > 0"),
    ({"pitchfork_gamma": 1e6}, "pitchfork_beta must be 0")])
def test_a_design_that_is_neither_is_refused_naming_the_parameter(changes, name):
    with pytest.raises(ParameterError, match=name):
        _config(_values(**changes))


def test_the_pitchfork_rest_amplitude_reaches_the_pitchfork_leg_only():
    values = _values(pitchfork_rest_amplitude=2e-4)
    assert _pitchfork_sweep(values).config.rest_amplitude == 2e-4
    (hopf, _) = _config(values)["legs"]
    assert leg_config(values, hopf, H).rest_amplitude == values["rest_amplitude"]


@pytest.mark.parametrize("rest", [0.0, -1e-4, 0.05])
def test_a_pitchfork_rest_amplitude_outside_zero_to_the_jump_is_refused_naming_it(rest):
    with pytest.raises(ParameterError, match=r"pitchfork_rest_amplitude must lie in \(0, "
                                             r"jump_amplitude = 0.02\), got"):
        _config(_values(pitchfork_rest_amplitude=rest))


@pytest.mark.parametrize("name", ["pitchfork_rest_amplitude", "rest_amplitude"])
def test_the_rest_amplitudes_describe_the_rule_that_refuses_them(name):
    (spec,) = [s for s in PARAMETERS if s.name == name]
    # what `ros2 param describe` shows: the rule moves with jump_amplitude, so in words
    assert spec.descriptor().additional_constraints == "in (0, jump_amplitude)"
    above_the_jump = 1.5 * _values()["jump_amplitude"]
    with pytest.raises(ParameterError, match=f"{name} must"):
        _config(_values(**{name: above_the_jump}))
