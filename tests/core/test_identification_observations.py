"""Every point a sweep can publish becomes an observation, by one rule (issue 14, item 3).

The sigma of a bracket: the normal quantile of its confidence, capped at that of
95 % (``BoundaryObservation.from_interval``). Quantiles below are the textbook
values of the standard normal (two-sided 95 %: 1.959964, 50 %: 0.674490).
"""
from __future__ import annotations

import math
from types import SimpleNamespace

import pytest

from bifmorph_nodes.core.identification import (
    BoundaryObservation,
    as_observations,
    compare_boundaries,
    flag_unconfirmed,
)
from bifmorph_nodes.core.validation import ParameterError

LOWER, UPPER = -468.2, -467.8
WIDTH = UPPER - LOWER
Z95 = 1.959964
Z50 = 0.674490


def sigma_of(confidence: float) -> float:
    return BoundaryObservation.from_interval(-468.0, 0.0, LOWER, UPPER, confidence).sigma


def test_a_nominal_95_percent_bracket_is_a_normal_interval():
    assert sigma_of(0.95) == pytest.approx(WIDTH / (2 * Z95), rel=1e-6)
    assert sigma_of(0.5) == pytest.approx(WIDTH / (2 * Z50), rel=1e-6)


@pytest.mark.parametrize("confidence", [1.0, math.nextafter(1.0, 0.0), 1 - 1e-9, 0.999, 0.96])
def test_a_surer_bracket_is_bounded_by_its_width(confidence):
    # the sweep publishes confidence exactly 1 when both ends are far from zero: the
    # onset is surely inside, known no better than a nominal interval of that width
    assert sigma_of(confidence) == pytest.approx(WIDTH / (2 * Z95), rel=1e-6)


def test_sigma_is_continuous_and_monotone_in_the_confidence():
    levels = [0.5, 0.8, 0.9, 0.94, 0.949, 0.95, 0.951, 0.99, 1.0]
    sigmas = [sigma_of(c) for c in levels]
    assert all(s1 >= s2 for s1, s2 in zip(sigmas, sigmas[1:], strict=False))
    assert sigma_of(0.95 - 1e-9) == pytest.approx(sigma_of(0.95 + 1e-9), rel=1e-6)


def test_a_ramp_bracket_without_a_confidence_gets_the_nominal_sigma():
    assert sigma_of(math.nan) == pytest.approx(WIDTH / (2 * Z95), rel=1e-6)


@pytest.mark.parametrize("confidence", [0.0, -0.1, 1.5, math.inf])
def test_a_confidence_outside_0_1_is_refused(confidence):
    with pytest.raises(ParameterError, match="confidence"):
        sigma_of(confidence)


def message(**fields) -> SimpleNamespace:
    """A BoundaryPoint message's fields (or a points.json entry)."""
    base = dict(a=-468.0, b=0.0, a_lower=LOWER, a_upper=UPPER, confidence_level=0.95,
                frequency=31.7, amplitude=0.06, subcritical=False, confirmed=True)
    return SimpleNamespace(**{**base, **fields})


def test_every_point_the_scheduler_can_publish_is_an_observation():
    points = [message(), message(confidence_level=1.0), message(confirmed=False),
              message(confidence_level=math.nan, subcritical=True),  # a ramp point
              message(confidence_level=None, amplitude=None)]        # NaN through JSON
    observations = as_observations(points)
    assert [o.confirmed for o in observations] == [True, True, False, True, True]
    assert all(o.sigma == pytest.approx(WIDTH / (2 * Z95), rel=1e-6) for o in observations)
    assert math.isnan(observations[-1].amplitude)


def test_a_malformed_point_is_named():
    with pytest.raises(ParameterError, match=r"points\[1\].*confidence"):
        as_observations([message(), message(confidence_level=2.0)])


def test_unconfirmed_points_flag_the_model_less_estimate():
    baseline = [message(b=b, a=-468.0 - 9 * b, a_lower=-468.2 - 9 * b, a_upper=-467.8 - 9 * b)
                for b in (-2.0, 0.0, 2.0)]
    measured = [message(b=b, a=-468.0 - 9 * b, a_lower=-468.2 - 9 * b, a_upper=-467.8 - 9 * b,
                        confirmed=b != 0.0) for b in (-2.0, 0.0, 2.0)]
    confirmed = compare_boundaries(baseline, baseline)
    assert not confirmed.low_confidence
    flagged = compare_boundaries(measured, baseline)
    assert flagged.low_confidence and "1 unconfirmed boundary points" in flagged.summary
    assert flagged.boundary_shift == pytest.approx(0.0, abs=1e-12)


def test_flag_unconfirmed_leaves_a_confirmed_estimate_alone():
    result = compare_boundaries([message()], [message()])
    assert flag_unconfirmed(result, as_observations([message()])) is result
    flagged = flag_unconfirmed(result, as_observations([message(confirmed=False)] * 2))
    assert flagged.low_confidence and "2 unconfirmed" in flagged.summary
