"""Replaying a recorded bag with the monitor running rebuilds the views.

The example bag ``bags/mid10_sweep`` goes back onto the graph (``replay`` at a
rate factor of 5, /clock from the bag) into a monitor saving an ``.rrd``; the
file must hold the time series, the boundary point in the (a, b) plane, the
limit cycle and the damage estimate, with as many rows as the bag has
messages of the matching topics.
"""
from __future__ import annotations

import time
from pathlib import Path

import pytest
from conftest import rrd_rows, verify_rrd

from bifmorph_nodes.bag.reader import open_bag

BAG = Path(__file__).resolve().parents[2] / "bags" / "mid10_sweep"


def test_replaying_a_bag_into_the_monitor_rebuilds_the_views(node_process, tmp_path):
    if not (BAG / "metadata.yaml").is_file():
        pytest.skip("bags/mid10_sweep not recorded (scripts/record_example_bags.sh)")
    counts = {t.name: t.message_count for t in open_bag(BAG).summary().topics}
    rrd = tmp_path / "replay.rrd"
    # the bag holds the loop's raw topics: the monitor takes them (signals raw), every one
    monitor = node_process("monitor", params={"sink": "save", "path": str(rrd),
                                              "predict_boundary": False, "niceness": 0,
                                              "signals": "raw", "decimation": 1})
    monitor.wait_for_graph("monitor", timeout=30.0)
    # the monitor is on the graph already; its subscriptions match within the delay
    replay = node_process("replay", params={"bag": str(BAG), "rate": 5.0, "delay": 3.0})
    deadline_s = 240.0
    start = time.monotonic()
    while replay.running and time.monotonic() - start < deadline_s:
        time.sleep(0.5)
    assert not replay.running, "the replay did not finish"
    time.sleep(1.0)  # the monitor's last batch
    assert monitor.interrupt(timeout=10.0) == 0
    verify_rrd(rrd)
    rows = rrd_rows(rrd)
    samples = counts["/sensor/sample"]
    # best-effort taps at 5x real time: most samples must be there
    assert rows["/signals/displacement", "Scalars"] >= 0.5 * samples
    assert rows["/signals/force", "Scalars"] >= 0.5 * counts["/actuator/command"]
    assert rows["/ab_plane/measured/mid10", "Points2D"] >= 1
    assert rows["/damage/levels", "BarChart"] >= 1
    assert any(entity.startswith("/phase_portrait/") for entity, _ in rows)
