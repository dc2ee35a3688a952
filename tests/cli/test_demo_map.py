"""``bifmorph demo``'s map part without a ROS graph: the plan file, the verdicts, the table.

The output must be honest: a true damage the map missed or misplaced, and a
found damage that matches none, are said so.
"""
from __future__ import annotations

import math

import pytest

from bifmorph_nodes.cli import build_parser
from bifmorph_nodes.cli._demo_map import (
    DEMO_PLAN,
    default_plan,
    format_maps,
    judge,
    map_entry,
    read_plan,
    truth_overrides,
)
from bifmorph_nodes.core.analysis.boundary import pitchfork_point
from bifmorph_nodes.core.models.panel import (
    DamageRegion,
    PanelModel,
    PanelParameters,
    section_damage,
)
from bifmorph_nodes.core.validation import ParameterError
from bifmorph_nodes.nodes.monitor import truth_from_lists
from bifmorph_nodes.tools.session import SessionResult

QUARTER = {"location": 0.25, "width": 0.0125, "level": 0.1}
MID = {"location": 0.5, "width": 0.0125, "level": 0.2}


def found(x, level, consistent=None):
    return {"location": x, "location_std": 0.004, "level": level, "level_std": 0.001,
            "consistent_locations": consistent if consistent is not None else [x]}


def test_each_true_damage_is_found_misplaced_or_not_found_and_extra_ones_are_false():
    verdicts = judge([QUARTER, MID], [found(0.2625, 0.1), found(0.8, 0.05)])
    assert [(v.truth, v.found and v.found["location"], v.verdict) for v in verdicts] == [
        (QUARTER, 0.2625, "found"),          # 0.0125 off: within LOCATION_MATCH
        (MID, 0.8, "misplaced"),             # the nearest left is 0.3 away
    ]
    verdicts = judge([QUARTER], [found(0.25, 0.1), found(0.5, 0.2)])
    assert [v.verdict for v in verdicts] == ["found", "false damage"]
    assert [v.verdict for v in judge([QUARTER, MID], [])] == ["not found", "not found"]
    assert judge([], []) == []


def result_with_map(damages, points_used=7):
    locations = [i / 80 for i in range(1, 80)]
    return SessionResult(
        scenario="multiple", phase="done", map_expected=True,
        points=[{"kind": 1, "station_position": 0.25, "b": 0.0}] * points_used,
        damage_map={"status": 0, "reason": "", "points_used": points_used,
                    "damages": damages, "locations": locations,
                    "identifiable": [True] * len(locations),
                    "identifiable_regions": [[0.00625, 0.99375]], "summary": "s",
                    "low_confidence": False})


def summary_of(entry):
    return {"plan": {"file": "plan.yaml", "points": 7, "stations": [0.25, 0.5]},
            "maps": {"map_multiple": {**entry, "scenario": "multiple"}}}


def test_the_table_says_when_a_damage_is_missed_and_when_the_truth_is_inconsistent():
    truth = (section_damage(0.5, 0.2), section_damage(0.25, 0.1))
    entry = map_entry(result_with_map([found(0.5, 0.19, consistent=[0.4875])]), truth)
    assert entry["failure"] == ""
    text = format_maps(summary_of(entry))
    assert "20% at 0.5" in text and "0.190±0.001" in text and "0.500±0.004" in text
    assert "found (dx +0.000, dlevel -0.010); truth outside the consistent locations" in text
    assert "10% at 0.25" in text and "not found" in text
    assert "LOW CONFIDENCE" not in text


def test_a_map_that_failed_or_never_came_is_a_failure_with_its_reason():
    failed = result_with_map([])
    failed.damage_map.update(status=1, reason="too few points")
    entry = map_entry(failed, (section_damage(0.25, 0.1),))
    assert entry["failure"] == "the damage map failed: too few points"
    assert "FAILED: the damage map failed: too few points" in format_maps(summary_of(entry))
    missing = SessionResult(scenario="quarter10", phase="done", map_expected=True)
    assert map_entry(missing, ())["failure"] == "the detector published no damage map"
    aborted = result_with_map([])
    aborted.phase = "aborted"
    assert map_entry(aborted, ())["failure"].startswith("the plan ended 'aborted'")


def test_a_healthy_map_without_damage_says_it_is_right():
    entry = map_entry(result_with_map([]), ())
    assert entry["verdicts"] == []
    assert "no damage found: right" in format_maps(summary_of(entry))


def test_the_monitor_reads_the_truth_the_demo_passes_it():
    truth = (DamageRegion(0.5, 0.0125, 0.2), DamageRegion(0.25, 0.0125, 0.1))
    overrides = truth_overrides(truth)
    assert truth_from_lists(overrides["monitor.truth_locations"],
                            overrides["monitor.truth_levels"]) == ((0.5, 0.2), (0.25, 0.1))
    assert truth_overrides(()) == {}          # healthy: the monitor's default, no truth
    assert truth_from_lists([0.0], [0.0]) == ()
    with pytest.raises(ParameterError, match="same length"):
        truth_from_lists([0.5], [])


def test_a_bad_plan_file_stops_the_demo_before_anything_starts(tmp_path, capsys):
    bad = tmp_path / "plan.yaml"
    bad.write_text("controller:\n  ros__parameters:\n    a: 1.0\n")
    with pytest.raises(SystemExit) as exit_:
        build_parser().parse_args(["demo", "--plan", str(bad)])
    assert exit_.value.code == 2
    assert "is not a plan" in capsys.readouterr().err
    bad.write_text("scheduler:\n  ros__parameters:\n    b_values: [0.0]\n")
    with pytest.raises(ParameterError, match="has no scheduler stations, kinds"):
        read_plan(bad)
    bad.write_text("scheduler: 3\n")
    with pytest.raises(ParameterError, match="section 'scheduler' has no ros__parameters"):
        read_plan(bad)


def test_the_shipped_plan_approaches_each_entry_from_its_healthy_pitchfork():
    """config/plan_demo.yaml (written by `bifmorph plan`): every entry's expected a* is the
    healthy panel's exact pitchfork point at its station and b."""
    plan = read_plan(default_plan())
    assert default_plan().name == DEMO_PLAN
    entries = list(zip(plan["scheduler.stations"], plan["scheduler.b_values"],
                       plan["scheduler.kinds"], plan["scheduler.expected_a"], strict=True))
    assert {x for x, *_ in entries} == set(plan["plant.stations"])
    for station, b, kind, expected_a in entries:
        assert kind == "pitchfork"
        panel = PanelModel(PanelParameters(sensor_location=station, actuator_location=station))
        assert math.isclose(expected_a, pitchfork_point(panel, b).a, rel_tol=1e-6)
