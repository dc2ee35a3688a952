"""Heavy neighbouring damages on the full panel (m = 80): the map tries two damages when no
single one is plausible.

The points are exact boundary points of the damaged panel (the model's own, no noise)
at the planner's 5-station plan (`bifmorph plan --stations 5 --period 0.001`, the map
campaign's), with the sigma of a point swept to a tolerance of 2.5e-4. Seed-1616 map
campaign, scenario 97 (22 % at x = 0.240 and 29 % at 0.206): one damage would need a
level past the fit's 0.5, so the search stopped at "no plausible support of 1 damage"
and reported "boundary deviates, no damage located" for a panel that had lost half the
stiffness of four sections.
"""
from __future__ import annotations

import pytest

from bifmorph_nodes.core.analysis.stability import SampledLoop
from bifmorph_nodes.core.identification.damage_map import DamageMapper, synthetic_points
from bifmorph_nodes.core.identification.station_predictions import PanelBoundaryModel
from bifmorph_nodes.core.models.panel import PanelParameters

#: The plan's (station, kind, b) entries.
PLAN = [(0.1, "pitchfork", -10.0), (0.1, "pitchfork", 10.0), (0.3, "pitchfork", 10.0),
        (0.35, "pitchfork", 10.0), (0.4, "pitchfork", -5.0), (0.4, "pitchfork", 10.0),
        (0.9, "pitchfork", -10.0)]
#: sigma of a point bracketed to 2.5e-4 of |a| at 95 % (tolerance / (2 * 1.96)).
RELATIVE_SIGMA = 6.4e-5


@pytest.fixture(scope="module")
def model():
    return PanelBoundaryModel(PanelParameters(), SampledLoop(0.001, hold="integrator"))


@pytest.mark.parametrize("damages", [{0.2: 0.29, 0.2375: 0.22}, {0.45: 0.3, 0.5: 0.3}],
                         ids=["scenario-97-at-nodes", "two-30-percent-at-the-middle"])
def test_two_heavy_neighbouring_damages_are_found_when_one_cannot_explain_them(
        model, damages):
    result = DamageMapper(model).fit(synthetic_points(model, PLAN, damages,
                                                      relative_sigma=RELATIVE_SIGMA))
    found = sorted((d.location, d.level) for d in result.damages)
    assert [x for x, _ in found] == pytest.approx(sorted(damages)), result.summary
    assert [level for _, level in found] == pytest.approx(
        [level for _, level in sorted(damages.items())], abs=0.01), result.summary
    assert not result.low_confidence, result.summary
