"""Campaigns with a plan (issue 15, item 7): the spec's plan groups and the map's figures.

The figures are checked on hand-made records whose outcome is counted by hand:
which found damage is the partner of which true one, whether the truth lies
inside the reported consistent locations, and the false damages.
"""
from __future__ import annotations

import math

import pytest
import yaml

from bifmorph_nodes.core.analysis.boundary import pitchfork_point
from bifmorph_nodes.core.analysis.stability import CONTINUOUS
from bifmorph_nodes.core.models.stations import station_plant
from bifmorph_nodes.core.validation import ParameterError
from bifmorph_nodes.tools.campaign.map_summary import (
    damage_outcomes,
    format_map_summary,
    match_damages,
    summarize_map,
    write_map_plots,
)
from bifmorph_nodes.tools.campaign.scenario import run_scenario
from bifmorph_nodes.tools.campaign.spec import load_spec
from bifmorph_nodes.tools.campaign.summary import summarize
from bifmorph_nodes.tools.launcher import config_path

PLAN = {"stations": [0.1, 0.1, 0.3], "b_values": [-10.0, 10.0, 10.0],
        "kinds": ["pitchfork"], "tolerances": [0.001], "expected_a": [363.1, 170.8, 12.4]}


def test_a_plan_group_runs_the_plans_entries_on_one_section_damages_of_5_to_30_percent():
    spec = load_spec({"seed": 2, "groups": [{"random": 60, "control_period": 0.001,
                                             "plan": PLAN}]})
    scenarios = spec.scenarios()
    assert all(s.plan == PLAN and s.b_values == (-10.0, 10.0, 10.0) for s in scenarios)
    damages = [d for s in scenarios for d in s.damage]
    assert {len(s.damage) for s in scenarios} == {0, 1, 2}
    assert all(d.width_sections == 1 and 0.05 <= d.level <= 0.3 for d in damages)
    # anywhere: not only on the station nodes
    assert sum(min(abs(d.location - x) for x in (0.1, 0.3)) > 0.05 for d in damages) > 10


def test_the_map_acceptance_spec_runs_the_demos_plan():
    # one shipped plan: the demo's map and the acceptance campaign run the same points
    spec = load_spec(config_path("campaign_map_acceptance.yaml"))
    demo = yaml.safe_load(config_path("plan_demo.yaml").read_text())
    entries = demo["scheduler"]["ros__parameters"]
    (group,) = spec.groups
    assert group["plan"] == entries and group["control_period"] == 0.001
    assert {s.plan == entries for s in spec.scenarios()} == {True}


def test_a_plan_is_read_from_a_bifmorph_plan_file_next_to_the_spec(tmp_path):
    plan_file = {"plant": {"ros__parameters": {"stations": [0.1, 0.3]}},
                 "scheduler": {"ros__parameters": PLAN}}
    (tmp_path / "plan.yaml").write_text(yaml.safe_dump(plan_file))
    (tmp_path / "spec.yaml").write_text(yaml.safe_dump(
        {"groups": [{"random": 2, "plan": "plan.yaml"}]}))
    from_file = load_spec(tmp_path / "spec.yaml")
    inline = load_spec({"groups": [{"random": 2, "plan": PLAN}]})
    assert from_file.digest == inline.digest
    assert from_file.scenarios() == inline.scenarios()


@pytest.mark.parametrize(("group", "words"), [
    ({"random": 2, "plan": {**PLAN, "kinds": ["flutter"]}},
     ["groups[0].plan", "kinds[0]", "flutter"]),
    ({"random": 2, "plan": {**PLAN, "stations": [0.1, 0.1]}},
     ["groups[0].plan", "stations must give one station per b value"]),
    ({"random": 2, "plan": {**PLAN, "colour": 1}}, ["groups[0].plan", "colour"]),
    ({"random": 2, "plan": "missing.yaml"}, ["groups[0].plan", "missing.yaml", "cannot be read"]),
    ({"scenarios": [{"b_values": [0.0]}], "plan": PLAN},
     ["groups[0].scenarios[0].b_values", "plan's b values"]),
])
def test_plan_errors_name_the_key_and_the_value(group, words):
    with pytest.raises(ParameterError) as error:
        load_spec({"groups": [group]})
    for word in words:
        assert word in str(error.value)


def test_groups_with_and_without_a_plan_do_not_mix():
    with pytest.raises(ParameterError, match="either all carry a plan or none"):
        load_spec({"groups": [{"random": 1, "plan": PLAN}, {"random": 1}]})


def test_matching_is_one_to_one_nearest_first_within_the_radius():
    assert match_damages([0.25, 0.5], [0.52, 0.27]) == {0: 1, 1: 0}
    # two found near one true damage: the nearer is its partner, the other is false
    assert match_damages([0.25], [0.3, 0.24]) == {0: 1}
    # more pairs beat a smaller distance: 0.3 -> 0.38 and 0.45 -> 0.5 (not 0.3 -> 0.5 alone)
    assert match_damages([0.3, 0.45], [0.38, 0.5]) == {0: 0, 1: 1}
    assert match_damages([0.25], [0.4]) == {}  # 0.15 away: beyond the radius


def _found(location, level, consistent, level_std=0.002):
    return {"location": location, "location_std": 0.01, "level": level,
            "level_std": level_std, "consistent_locations": consistent}


def _record(index, truth, found, noise=0.0, stations=(0.1, 0.3, 0.35, 0.4, 0.9)):
    return {"index": index, "cpu_time": 2.0,
            "scenario": {"noise": noise, "b_values": [10.0], "control_period": 0.001},
            "truth": {"damaged": bool(truth), "stations": list(stations),
                      "damages": [{"location": x, "width": 0.0125, "level": lv}
                                  for x, lv in truth]},
            "points": [], "map_error": None,
            "map": {"detected": bool(found), "damages": found}}


RECORDS = [
    # 1: found well; inside its consistent set (0.2625 is within half a section of 0.2625)
    _record(0, [(0.26, 0.2)], [_found(0.2625, 0.19, [0.25, 0.2625, 0.275])]),
    # 2: on the station node 0.3: must be within one section; found 0.325 is 0.0244 off
    _record(1, [(0.3, 0.15)], [_found(0.325, 0.15, [0.3125, 0.325])]),
    # 3 + 4: two damages, one missed (5 %: level error 0.05), a false one at 0.8
    _record(2, [(0.6, 0.25), (0.7, 0.05)], [_found(0.61, 0.21, [0.6125, 0.625]),
                                            _found(0.85, 0.04, [0.85])], noise=6.4e-5),
    # healthy, clean
    _record(3, [], []),
    # healthy with a false damage
    _record(4, [], [_found(0.5, 0.06, [0.5])]),
]


def test_outcomes_of_hand_made_scenarios():
    first, false = damage_outcomes(RECORDS[0])
    assert false == 0 and first[0]["located"] and first[0]["inside_consistent"]
    assert first[0]["level_error"] == pytest.approx(-0.01)
    station, _ = damage_outcomes(RECORDS[1])
    assert station[0]["on_station_node"] and not station[0]["located"]
    assert not station[0]["inside_consistent"]  # 0.3 is 0.0125 from 0.3125: not within 1/160
    pair, false = damage_outcomes(RECORDS[2])
    assert false == 1  # 0.85 is 0.15 from 0.7
    assert pair[0]["located"] and not pair[0]["level_within"]  # 0.21 for 0.25: 0.04 off
    assert not pair[1]["found"] and pair[1]["level_error"] == pytest.approx(-0.05)


def test_a_truth_among_the_split_locations_is_calibrated_and_counted_apart():
    # a pair fitted as one damage between them: the parts' places are the split locations
    merged = {**_found(0.7875, 0.15, [0.7875], level_std=0.01),
              "split_locations": [0.7, 0.7375, 0.85, 0.8625]}
    records = [_record(0, [(0.738, 0.094), (0.857, 0.086)], [merged]),
               _record(1, [(0.26, 0.2)], [_found(0.2625, 0.19, [0.2625], level_std=0.006)])]
    pair, false = damage_outcomes(records[0])
    assert false == 0 and [o["found"] for o in pair] == [True, False]
    assert pair[0]["inside_reported"] and not pair[0]["inside_consistent"]
    assert not pair[1]["inside_reported"]  # missed: outside, whatever the sets hold
    m = summarize(records)["map"]
    assert (m["calibration"]["hits"], m["calibration_consistent_only"]["hits"]) == (2, 1)
    assert m["consistent_candidates"]["median_abs"] == 1
    assert m["reported_candidates"]["max_abs"] == 5
    # levels inside +-1.96 sds: 0.15 +- 0.01 for 0.094 is not; 0.19 +- 0.006 for 0.2 is
    assert (m["level_coverage"]["hits"], m["level_coverage"]["n"]) == (1, 2)
    assert "inside its 95 % sd" in format_map_summary(summarize(records))


def test_summary_counts_and_wilson_intervals_of_hand_made_scenarios(tmp_path):
    summary = summarize(RECORDS)
    assert summary["kind"] == "map"
    m = summary["map"]
    # 4 true damages; inside: only the first; located (level >= 10 %): 1st and 3rd of 3
    assert (m["true_damages"], m["calibration"]["hits"], m["calibration"]["n"]) == (4, 1, 4)
    assert (m["located"]["hits"], m["located"]["n"]) == (2, 3)
    assert m["not_located"] == [0.3]
    # levels within 0.03: 1st (0.01) and 2nd (0.0); 3rd 0.04 off, 4th missed (0.05)
    assert (m["level_within"]["hits"], m["level_within"]["n"]) == (2, 4)
    # found damages 5 (1 + 1 + 2 + 0 + 1): false ones at 0.85 and on the healthy panel
    assert (m["false_damage_rate"]["hits"], m["false_damage_rate"]["n"]) == (2, 5)
    assert (m["healthy_false_alarm_rate"]["hits"], m["healthy_false_alarm_rate"]["n"]) == (1, 2)
    # Wilson interval of 2/3 at 95 % (z = 1.959964), by its closed form
    z, n, p = 1.959964, 3, 2 / 3
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    assert (m["located"]["low"], m["located"]["high"]) == pytest.approx(
        (centre - half, centre + half), abs=1e-6)
    acceptance = summary["acceptance"]
    assert not acceptance["calibration"]["met"] and not acceptance["false_damage_rate"]["met"]
    assert set(summary["by_noise"]) == {"0.0", "6.4e-05"}
    assert summary["by_noise"]["6.4e-05"]["true_damages"] == 2
    text = format_map_summary(summary)
    assert "not located (level >= 10 %) at x = 0.3" in text and "NOT met" in text
    assert [p.name for p in write_map_plots(summary, tmp_path)] == ["map_found_vs_true.png"]
    assert summarize_map(RECORDS[3:4])["map"]["healthy_false_alarm_rate"]["rate"] == 0.0


def test_levels_are_counted_apart_for_single_damages_pairs_and_away_from_the_ends():
    near_end = _record(5, [(0.02, 0.1)], [_found(0.05, 0.02, [0.0375, 0.05])])
    m = summarize([*RECORDS, near_end])["map"]
    # single: the 1st and 2nd within, 0.02's 0.08 off; the pair's two both not
    assert (m["level_within_alone"]["hits"], m["level_within_alone"]["n"]) == (2, 3)
    assert (m["level_within_pairs"]["hits"], m["level_within_pairs"]["n"]) == (0, 2)
    # farther than END_MARGIN from an end: all but the one at 0.02
    assert (m["level_within_inner"]["hits"], m["level_within_inner"]["n"]) == (2, 4)
    text = format_map_summary(summarize([*RECORDS, near_end]))
    assert "of damages in pairs        0.0% (0/2" in text


def test_a_plan_scenario_records_every_point_the_map_and_the_truth():
    # one coarse pitchfork entry at x = 1/4 (a few seconds); 10 % there moves it by -9.1 %
    spec = load_spec({"max_time": 500.0, "groups": [{"scenarios": [
        {"control_period": 0.001, "damage": [{"location": 0.25, "width_sections": 1,
                                              "level": 0.1}]}],
        "plan": {"stations": [0.25], "b_values": [0.0], "kinds": ["pitchfork"],
                 "tolerances": [0.008]}}]})
    (scenario,) = spec.scenarios()
    record = run_scenario(scenario, spec.b_grid, spec.max_time)
    (point,) = record["points"]
    exact = pitchfork_point(station_plant(scenario.panel(), 0.25), 0.0, CONTINUOUS).a
    assert exact == pytest.approx(57.45 * (1 - 0.091), rel=0.01)
    assert (point["station"], point["kind"]) == (0.25, "pitchfork")
    assert point["predicted"] == pytest.approx(exact, rel=1e-9)
    assert abs(point["a"] - exact) <= 1.5 * 0.008 * exact and point["sigma"] > 0
    assert record["truth"]["damages"] == [{"location": 0.25, "width": 0.0125, "level": 0.1}]
    # one point cannot place a damage (a location and a level): the map says so
    assert record["map"]["damages"] == [] and record["map"]["points_used"] == 1
    assert record["map_error"] is None and record["sweep"]["phase"] == "done"
