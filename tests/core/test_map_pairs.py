"""Pairs of damages on the full panel (m = 80): search, selection and honest uncertainties.

The points are exact boundary points of the damaged panel (the model's own, no noise)
at the 5-station plan the planner wrote before it counted the map's model error (`bifmorph
plan --stations 5 --period 0.001` then, the seed-1616 map campaign's: 7 points), with the
sigma of a point swept to a tolerance of 2.5e-4. The pairs come from the seed-1616 map
campaign, where the map had reported them wrongly:

- scenario 97 (22 % at 0.240 and 29 % at 0.206): one damage would need a level past
  the fit's 0.5, and the search stopped at "no plausible support of 1 damage";
- scenario 89 (28 % at 0.2125 and 11 % at 0.3875): the true pair ranked 53rd of 381
  on the healthy sensitivities, and the map reported 21 % at 0.175 + 19 % at 0.325;
- two pairs whose single-damage fit the goodness-of-fit test accepts (chi2 12-14 for 5
  degrees of freedom): the map stopped at one damage;
- scenario 39 (20 % at 0.5375, 15 % at 0.8625): another pair fits nearly as well, and
  the map's consistent locations and level stds left it out;
- scenario 70 (9.4 % at 0.7375, 8.6 % at 0.8625): fitted as one damage between them,
  with the truth outside every reported location.
"""
from __future__ import annotations

import pytest
from scipy import stats

from bifmorph_nodes.core.analysis.stability import SampledLoop
from bifmorph_nodes.core.identification.damage_map import (
    SELECTION_ALPHA,
    DamageMapper,
    synthetic_points,
)
from bifmorph_nodes.core.identification.map_profiles import PROFILE_NEIGHBOURS
from bifmorph_nodes.core.identification.panel_fit import SET_CONFIDENCE
from bifmorph_nodes.core.identification.station_predictions import PanelBoundaryModel
from bifmorph_nodes.core.models.panel import PanelParameters

#: The plan's (station, kind, b) entries.
PLAN = [(0.1, "pitchfork", -10.0), (0.1, "pitchfork", 10.0), (0.3, "pitchfork", 10.0),
        (0.35, "pitchfork", 10.0), (0.4, "pitchfork", -5.0), (0.4, "pitchfork", 10.0),
        (0.9, "pitchfork", -10.0)]
#: sigma of a point bracketed to 2.5e-4 of |a| at 95 % (tolerance / (2 * 1.96)).
RELATIVE_SIGMA = 6.4e-5
LOOP = SampledLoop(0.001, hold="integrator")
SPACING = 1 / 80


@pytest.fixture(scope="module")
def model():
    return PanelBoundaryModel(PanelParameters(), LOOP)


def points(model, damages):
    return synthetic_points(model, PLAN, damages, relative_sigma=RELATIVE_SIGMA)


def holds(locations, x: float) -> bool:
    return any(abs(c - x) < SPACING / 2 for c in locations)


def assert_found(result, damages):
    found = sorted((d.location, d.level) for d in result.damages)
    assert [x for x, _ in found] == pytest.approx(sorted(damages)), result.summary
    assert [level for _, level in found] == pytest.approx(
        [level for _, level in sorted(damages.items())], abs=0.01), result.summary
    assert not result.low_confidence, result.summary


@pytest.mark.parametrize("damages", [{0.2: 0.29, 0.2375: 0.22}, {0.45: 0.3, 0.5: 0.3}],
                         ids=["scenario-97-at-nodes", "two-30-percent-at-the-middle"])
def test_two_heavy_neighbouring_damages_are_found_when_one_cannot_explain_them(
        model, damages):
    assert_found(DamageMapper(model).fit(points(model, damages)), damages)


def test_a_heavy_pair_is_found_though_the_healthy_sensitivities_rank_it_far_down(model):
    damages = {0.2125: 0.279, 0.3875: 0.107}
    assert_found(DamageMapper(model).fit(points(model, damages)), damages)


@pytest.mark.parametrize("damages", [{0.6: 0.15, 0.75: 0.1}, {0.7: 0.2, 0.8: 0.2}])
def test_a_pair_is_tested_for_two_damages_though_one_fits_acceptably(model, damages):
    result = DamageMapper(model).fit(points(model, damages))
    one = dict(result.selection)[1]
    # the premise: the goodness-of-fit test alone would have stopped at one damage
    assert one <= stats.chi2.ppf(1 - SELECTION_ALPHA, len(PLAN) - 2)
    assert_found(result, damages)


def test_a_pair_that_fits_nearly_as_well_is_consistent_and_inside_the_level_stds(model):
    data = points(model, {0.5375: 0.197, 0.8625: 0.146})
    result = DamageMapper(model).fit(data)
    # the other pair, fitted on a model that has only its two candidates
    other = (0.525, 0.8125)
    alternative = DamageMapper(PanelBoundaryModel(PanelParameters(), LOOP,
                                                  candidate_locations=other)).fit(data)
    assert [d.location for d in alternative.damages] == list(other)
    assert alternative.chi2 - result.chi2 <= stats.chi2.ppf(SET_CONFIDENCE, 1)
    found = sorted(result.damages, key=lambda d: d.location)
    assert [d.location for d in found] == pytest.approx([0.5375, 0.8625])
    for damage, moved in zip(found, alternative.damages, strict=True):
        assert holds(damage.consistent_locations, moved.location), result.summary
        assert abs(moved.level - damage.level) <= 3 * damage.level_std, result.summary


def test_a_pair_fitted_as_one_damage_reports_where_its_parts_may_be(model):
    damages = {0.7375: 0.094, 0.8625: 0.086}
    result = DamageMapper(model).fit(points(model, damages))
    (damage,) = result.damages  # the pair cannot be told from one damage between them
    assert 0.7375 < damage.location < 0.8625
    assert damage.level == pytest.approx(sum(damages.values()), abs=0.04)
    for x in damages:
        assert not holds(damage.consistent_locations, x)
        assert holds(damage.split_locations, x), result.summary
    assert max(abs(x - damage.location) for x in damage.split_locations) <= (
        PROFILE_NEIGHBOURS + 0.5) * SPACING
    assert "split x in" in result.summary


def test_a_damage_on_a_station_node_has_no_split(model):
    result = DamageMapper(model).fit(points(model, {0.3: 0.1}))
    (damage,) = result.damages
    assert (damage.location, damage.split_locations) == (pytest.approx(0.3), ())
    assert damage.level == pytest.approx(0.1, abs=0.005)
