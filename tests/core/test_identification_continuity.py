"""PanelDamageIdentifier: estimates that depend continuously on the points; the demo's
scenario on the sampled loop; loops it refuses; solves that fail.

The demo's points come from :func:`.boundary.hopf_point` of the true damaged
panel on the same sampled loop (what ``cli/demo.py: predicted_points`` prints),
an independent solver of the identifier's own Hopf Newton.
"""
import numpy as np
import pytest

from bifmorph_nodes.core.analysis.boundary import hopf_point
from bifmorph_nodes.core.analysis.stability import SampledLoop
from bifmorph_nodes.core.identification import (
    BoundaryObservation,
    PanelDamageIdentifier,
    UnsupportedLoopError,
)
from bifmorph_nodes.core.models.panel import PanelModel, PanelParameters, section_damage
from bifmorph_nodes.core.validation import BifmorphError, ConvergenceError

#: Measurement sigma of the scenarios: 0.03 % of |a| (the demo's sweeps: 0.02-0.05 %).
RELATIVE_SIGMA = 3e-4
#: Relative perturbation of every a and sigma in the continuity test.
PERTURBATION = 1e-9
#: b design of the continuity scenarios (3 points: the detector's first estimates).
CONTINUITY_B = (-2.0, 0.0, 2.0)
#: (location, level) or None (healthy).
SCENARIOS = [None, (0.5, 0.1), (0.25, 0.1), (0.45, 0.2)]

_IDENTIFIERS = {}


def identifier_for(period):
    if period not in _IDENTIFIERS:
        _IDENTIFIERS[period] = PanelDamageIdentifier(
            PanelParameters(), SampledLoop(period, hold="integrator"))
    return _IDENTIFIERS[period]


def observations(a_values, b_values, offsets=None):
    offsets = np.zeros(len(a_values)) if offsets is None else offsets
    return [BoundaryObservation(a + RELATIVE_SIGMA * abs(a) * d, b, RELATIVE_SIGMA * abs(a))
            for a, b, d in zip(a_values, b_values, offsets, strict=True)]


@pytest.mark.parametrize("period", [0.0005, 0.001])
def test_estimate_is_continuous_in_the_points(period):
    """1e-9 relative on every a and sigma: same best location, level within 1e-6."""
    ident = identifier_for(period)
    rng = np.random.default_rng(3)
    for truth in SCENARIOS:
        if truth is None:
            a_values = [ident.healthy_point(b).a for b in CONTINUITY_B]
        else:
            a_values = ident.model_boundary(*truth, CONTINUITY_B)
        points = observations(a_values, CONTINUITY_B, rng.uniform(-0.5, 0.5, len(a_values)))
        base = ident.identify(points)
        for _ in range(2):
            signs = rng.choice([-1.0, 1.0], size=(len(points), 2))
            moved = [BoundaryObservation(p.a * (1 + PERTURBATION * s[0]), p.b,
                                         p.sigma * (1 + PERTURBATION * s[1]))
                     for p, s in zip(points, signs, strict=True)]
            again = ident.identify(moved)
            assert again.best_location == base.best_location, truth
            assert abs(again.best_level - base.best_level) < 1e-6, truth
            assert again.damage_detected == base.damage_detected, truth


def demo_points(truth, b_values, loop):
    damage = () if truth is None else (section_damage(*truth),)
    model = PanelModel(PanelParameters(damage=damage))
    return observations([hopf_point(model, b, loop).a for b in b_values], b_values)


def test_demo_scenario_on_the_sampled_loop():
    """h = 0.001, b = -2 and +2 (the demo): 10 % at 1/2 found, healthy and 1/4 not."""
    ident = identifier_for(0.001)
    b_values = (-2.0, 2.0)
    mid = ident.identify(demo_points((0.5, 0.1), b_values, ident.loop))
    assert mid.damage_detected and mid.best_location == 0.5
    assert mid.best_level == pytest.approx(0.10, abs=0.01)
    healthy = ident.identify(demo_points(None, b_values, ident.loop))
    assert not healthy.damage_detected
    quarter = ident.identify(demo_points((0.25, 0.1), b_values, ident.loop))
    assert not quarter.damage_detected
    assert not quarter.identifiable[ident.locations.index(0.25)]
    assert quarter.low_confidence and "not identifiable" in quarter.summary


def test_loop_whose_first_instability_is_not_flutter_is_refused():
    """h = 0.0025 (plant's integrator): mode 3 (omega ~ 88) goes unstable first."""
    ident = PanelDamageIdentifier(PanelParameters(), SampledLoop(0.0025, hold="integrator"))
    with pytest.raises(UnsupportedLoopError) as caught:
        ident.healthy_point(0.0)
    message = str(caught.value)
    assert isinstance(caught.value, BifmorphError)
    assert "h=0.0025" in message and "flutter" in message and "h <=" in message


def test_a_failed_model_solve_is_flagged_not_kept_as_a_linear_fit(monkeypatch):
    ident = identifier_for(0.001)
    # 30 % at x = 0.3, counted as identifiable: its neighbours fit nearly as well and
    # are refined too
    points = observations(ident.model_boundary(0.3, 0.3, CONTINUITY_B), CONTINUITY_B)
    monkeypatch.setattr(ident, "identifiability_factor", 0.1)
    clean = ident.identify(points)
    assert not clean.low_confidence and "failed" not in clean.summary
    solve = ident.model_boundary

    def failing_off_truth(location, level, b_values):
        if location != 0.3:
            raise ConvergenceError("forced failure")
        return solve(location, level, b_values)

    monkeypatch.setattr(ident, "model_boundary", failing_off_truth)
    flagged = ident.identify(points)
    assert flagged.best_location == 0.3 and flagged.low_confidence
    assert "model Hopf solve failed at x = " in flagged.summary

    def failing_everywhere(location, level, b_values):
        raise ConvergenceError("forced failure")

    monkeypatch.setattr(ident, "model_boundary", failing_everywhere)
    with pytest.raises(BifmorphError, match="best-fitting candidate x = 0.3"):
        ident.identify(points)


def test_no_choice_hinges_on_how_rounding_orders_near_equal_numbers():
    """The refine cut and the least-damage rule among tied fits, swapped by 1e-12."""
    ident = identifier_for(0.001)
    n = len(ident.locations)
    identifiable = np.ones(n, dtype=bool)
    levels = np.full(n, 0.2)
    chi2 = np.full(n, 100.0)
    chi2[[5, 9, 20]] = [0.0, 1.0, 1.0 + 1e-12]
    swapped = chi2.copy()
    swapped[[9, 20]] = chi2[[20, 9]]
    first = ident._refine_order(chi2, levels, identifiable, window=50.0)
    second = ident._refine_order(swapped, levels, identifiable, window=50.0)
    assert sorted(first) == sorted(second) and {5, 9, 20} <= set(first)
    tied = np.full(n, 100.0)
    tied[[3, 7]] = [0.0, 0.005]
    near = levels.copy()
    near[[3, 7]] = [0.1, 0.1 + 1e-13]
    flipped = levels.copy()
    flipped[[3, 7]] = [0.1 + 1e-13, 0.1]
    assert ident._best(tied, near) == ident._best(tied, flipped) == 3
