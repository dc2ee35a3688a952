"""Smoke test of ``make bench``: report formatting, and one short ROS loop measurement.

Not a benchmark (``make bench`` is not part of ``make test``): it checks
that the report writer holds what it is given and that the loop and
ping-pong measurements run end to end, against independent numbers (the
plant's control period links steps and simulated time).
"""
from __future__ import annotations

import json

import pytest

from bifmorph_nodes.tools.bench.report import (
    Row,
    format_markdown,
    format_spread,
    format_text,
    machine_info,
    summarize,
    write_report,
)
from bifmorph_nodes.tools.bench.ros_loop import measure_loop, measure_pingpong

#: The plant's default control period h (tau per step; DESIGN.md).
CONTROL_PERIOD = 0.0005

ROWS = [Row("ROS loop", "steps/s", "1234", "ping-pong 1500", 0.8227, ">= 0.8x", True),
        Row("recorder", "drops", "0", goal="zero drops", met=False),
        Row("identification", "a | b", "1")]


def test_summarize_gives_median_quartile_range_and_extremes():
    summary = summarize([5.0, 1.0, 4.0, 2.0, 3.0])
    assert summary["median"] == 3.0
    assert summary["iqr"] == pytest.approx(2.0)  # quartiles 2 and 4
    assert (summary["min"], summary["max"], summary["repeats"]) == (1.0, 5.0, 5)
    assert format_spread(summary, ".0f") == "3 [1-5] (n=5)"
    assert format_spread(summarize([2.5]), ".1f") == "2.5"
    with pytest.raises(ValueError, match="at least one"):
        summarize([])


def test_machine_info_names_the_machine_and_versions():
    machine = machine_info()
    assert machine["nproc"] >= 1
    assert len(machine["load_average"]) == 3
    assert set(machine["versions"]) >= {"numpy", "scipy", "ros-jazzy-rclpy"}
    assert machine["date"][:2] == "20"


def test_text_and_markdown_tables_hold_every_row_and_the_machine():
    machine = machine_info()
    text = format_text(ROWS, machine).splitlines()
    assert len(text) == 1 + 1 + len(ROWS) + 2  # header, rule, rows, blank, machine
    assert "0.823x" in text[2] and text[2].rstrip().endswith("met")
    assert text[3].rstrip().endswith("NOT met")
    assert text[-1].startswith("machine: ") and machine["cpu"] in text[-1]
    markdown = format_markdown(ROWS, machine, notes=["a note"]).splitlines()
    table = [line for line in markdown if line.startswith("|")]
    assert len(table) == 2 + len(ROWS)
    assert all(line.count("|") - line.count("\\|") == 8 for line in table)  # 7 columns
    assert "- a note" in markdown


def test_write_report_writes_json_and_markdown(tmp_path):
    json_path, md_path = write_report(tmp_path / "bench", ROWS, machine_info(),
                                      {"ros_loop": {"ratio": 0.8227}}, notes=["n"])
    loaded = json.loads(json_path.read_text())
    assert [r["figure"] for r in loaded["rows"]] == [r.figure for r in ROWS]
    assert loaded["details"]["ros_loop"]["ratio"] == 0.8227
    assert loaded["machine"]["nproc"] >= 1
    assert md_path.read_text().count("\n|") == 2 + len(ROWS)


@pytest.mark.timeout(180)
def test_ros_loop_and_pingpong_measure_a_running_loop(tmp_path):
    loop = measure_loop(tmp_path, warmup=0.3, duration=1.2)
    assert loop["fault"] == ""
    assert loop["steps_per_second"] > 50  # ~1500/s idle; far lower only if stalled
    # status carries step k at sim_time k h: the two slopes differ by exactly h
    assert loop["tau_per_second"] / loop["steps_per_second"] == pytest.approx(CONTROL_PERIOD,
                                                                              rel=1e-6)
    for wire in ("messages", "serialized"):  # the baseline and the like-for-like one
        pingpong = measure_pingpong(tmp_path, warmup=0.3, duration=1.0, wire=wire)
        assert pingpong["round_trips"] > 50
        assert pingpong["round_trips_per_second"] == pytest.approx(
            pingpong["round_trips"] / pingpong["seconds"])
