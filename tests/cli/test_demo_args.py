"""``bifmorph demo``'s --scenario and --damage, through the cli's parser (no ROS graph)."""
from __future__ import annotations

import math
from pathlib import Path

import pytest

from bifmorph_nodes.cli import build_parser
from bifmorph_nodes.cli.demo import DAMAGE_RUN, damage_overrides, damaged_runs, format_summary
from bifmorph_nodes.core.models.panel import DamageRegion
from bifmorph_nodes.nodes.plant import damage_from_lists


def parse(*argv):
    return build_parser().parse_args(["demo", *argv])


def parse_error(capsys, *argv) -> str:
    with pytest.raises(SystemExit) as exit_:
        parse(*argv)
    assert exit_.value.code == 2
    return capsys.readouterr().err


def test_unknown_scenario_stops_before_anything_runs(capsys):
    err = parse_error(capsys, "--scenario", "bogus")
    assert "argument --scenario: unknown scenario 'bogus'; " \
           "valid: healthy, mid10, mid20, multiple, quarter10" in err


@pytest.mark.parametrize(("text", "expected"), [
    ("0.5:0.0125", "--damage must be X:WIDTH:LEVEL (three numbers), got '0.5:0.0125'"),
    ("a:b:c", "--damage must be X:WIDTH:LEVEL (three numbers), got 'a:b:c'"),
    ("0.5:0.0125:1.5", "--damage '0.5:0.0125:1.5': "),
    ("1.2:0.0125:0.1", "--damage '1.2:0.0125:0.1': "),
])
def test_bad_damage_names_the_flag_and_the_value(capsys, text, expected):
    err = parse_error(capsys, "--damage", text)
    assert f"argument --damage: {expected}" in err


def test_level_out_of_range_says_what_is_allowed(capsys):
    err = parse_error(capsys, "--damage", "0.5:0.0125:1.5")
    assert "[0, 1)" in err and "1.5" in err


def test_default_runs_mid10_after_healthy():
    assert damaged_runs(parse()) == {"mid10": (DamageRegion(0.5, 1 / 80, 0.1),)}


def test_damage_is_one_run_with_every_region_beside_the_scenarios():
    runs = damaged_runs(parse("--damage", "0.3:0.025:0.2", "--damage", "0.8:0.0125:0.15",
                              "--scenario", "quarter10", "--scenario", "healthy"))
    assert runs == {"quarter10": (DamageRegion(0.25, 1 / 80, 0.1),),
                    DAMAGE_RUN: (DamageRegion(0.3, 0.025, 0.2),
                                 DamageRegion(0.8, 0.0125, 0.15))}
    # only --damage: no default scenario
    assert list(damaged_runs(parse("--damage", "0.3:0.025:0.2"))) == [DAMAGE_RUN]


def test_damage_overrides_give_the_plant_those_regions():
    regions = (DamageRegion(0.3, 0.025, 0.2), DamageRegion(0.8, 0.0125, 0.15))
    overrides = damage_overrides(regions)
    # the plant's own reading of its three lists gives the same panel back
    assert damage_from_lists(overrides["plant.damage_locations"],
                             overrides["plant.damage_widths"],
                             overrides["plant.damage_levels"]) == regions
    assert overrides["plant.scenario"] == DAMAGE_RUN


def test_summary_lists_every_true_region():
    entry = {"points": [], "predicted_a": {}, "steps_per_second": math.nan,
             "truth": [{"location": 0.3, "width": 0.025, "level": 0.2},
                       {"location": 0.8, "width": 0.0125, "level": 0.15}],
             "estimates": {"model-based": {
                 "best_location": 0.31, "best_location_std": 0.01, "best_level": 0.2,
                 "best_level_std": 0.02, "damage_detected": True, "summary": "s"}},
             "failed_estimates": {}}
    text = format_summary({"control_period": 0.001, "wall_time": 1.0,
                           "scenarios": {DAMAGE_RUN: entry}}, out=Path("o"))
    assert "20% at x=0.3 + 15% at x=0.8" in text
