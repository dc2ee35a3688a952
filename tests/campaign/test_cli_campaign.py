"""``bifmorph campaign``: argument errors, and the summary of a results directory."""
from __future__ import annotations

import json

from bifmorph_nodes.cli import main
from bifmorph_nodes.tools.bench.campaign import table_rows
from bifmorph_nodes.tools.campaign.spec import random_spec
from bifmorph_nodes.tools.campaign.store import ResultStore


def test_run_needs_a_spec_or_random(capsys, tmp_path):
    assert main(["campaign", "run", "--output", str(tmp_path)]) == 2
    assert "either SPEC.yaml or --random" in capsys.readouterr().err


def _record(index, level, detected, a, predicted):
    station = level if index % 2 else 0.0
    return {"index": index, "cpu_time": 2.0,
            "scenario": {"control_period": 0.001, "b_values": [0.0]},
            "truth": {"damaged": level > 0, "station_level": station, "max_level": level},
            "points": [{"b": 0.0, "a": a, "a_lower": a - 0.2, "a_upper": a + 0.2,
                        "confirmed": True, "predicted": predicted,
                        "relative_error": (a - predicted) / abs(predicted),
                        "covered": abs(a - predicted) <= 0.2,
                        "agrees": abs(a - predicted) <= 1e-3 * abs(predicted)}],
            "estimate": {"detected": detected, "best_level": level, "location_error": 0.0,
                         "level_error": 0.0, "station_level_error": 0.01},
            "estimate_error": None}


def test_summary_writes_json_and_plots_from_the_records(tmp_path, capsys):
    store = ResultStore(tmp_path, random_spec(8, 0.001))
    levels = [0.0, 0.02, 0.05, 0.08, 0.1, 0.15, 0.2, 0.3]
    hits = [False, False, True, False, True, True, True, True]
    for i, (level, hit) in enumerate(zip(levels, hits, strict=True)):
        store.append(_record(i, level, hit, -415.0 - 0.1 * i, -415.0))
    assert main(["campaign", "summary", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["scenarios"] == 8
    assert summary["estimates"]["false_alarm_rate"]["rate"] == 0.0
    assert summary["pod"]["all_damaged"]["status"] == "ok"
    for name in ("pod_station.png", "pod_all_damaged.png", "point_errors.png"):
        assert (tmp_path / name).stat().st_size > 1000
    assert "points found" in capsys.readouterr().out


def test_bench_rows_judge_the_speedup_goal():
    report = {"scenarios": 4, "control_period": 0.001, "scenarios_per_cpu_s": 0.2,
              "cpu_s_per_scenario": 5.0, "wall_s": {"1": 20.0, "2": 11.0}, "speedup": 20 / 11}
    rate, speedup = table_rows(report)
    assert speedup.met is True and speedup.ratio == 20 / 11
    report["speedup"] = 1.5
    assert table_rows(report)[1].met is False
