"""What the Rerun monitor costs the closed loop (issue 6: at most 10 %).

Plant + controller in lockstep with and without a monitor saving an ``.rrd``,
interleaved A B A B so that load drift on the shared cores cancels; the
figure is the median of the per-round ratios, the worst round beside it
(issue 16: the goal holds in every full run). The monitor takes the plant's
batched trace (``plant/trace``, the plant's default ``trace_batch``); the plant
publishes it in both arms. The monitor's one-off boundary prediction is
switched off: it is a start-up job at nice 19, not the steady-state cost
measured here.
"""
from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from ..testing import NodeProcess
from .report import Row, format_spread, summarize
from .ros_loop import (
    GRAPH_TIMEOUT,
    StatusProbe,
    loop_processes,
    private_domain,
    retried,
    start_loop,
)

#: The monitor may cost the loop at most this fraction of its rate (issue 6).
COST_GOAL = 0.10


@retried
def measure(log_dir: Path, warmup: float, duration: float, *, monitor: bool) -> float:
    """Loop steps per second, with or without a monitor process."""
    with private_domain() as domain_id, StatusProbe(domain_id) as probe:
        processes = loop_processes(domain_id, log_dir)
        extra = []
        if monitor:
            extra.append(NodeProcess("monitor", params={
                "sink": "save", "path": str(log_dir / "bench.rrd"), "predict_boundary": False},
                domain_id=domain_id, log_path=log_dir / "monitor.log"))
        try:
            for process in extra:
                process.start()
                process.wait_for_graph("monitor", subscribers=["plant/trace"],
                                       timeout=GRAPH_TIMEOUT)
            start_loop(processes)
            return probe.rate(warmup, duration)["steps_per_second"]
        finally:
            for process in [*reversed(processes), *extra]:
                process.close()


def run(quick: bool = False, log_dir=None) -> dict:
    """Interleaved rounds of the loop without and with the monitor."""
    rounds, warmup, duration = (2, 1.0, 3.0) if quick else (5, 2.0, 6.0)
    log_dir = Path(log_dir or tempfile.mkdtemp(prefix="bifmorph-bench-monitor-"))
    without, with_monitor = [], []
    for _ in range(rounds):
        without.append(measure(log_dir, warmup, duration, monitor=False))
        with_monitor.append(measure(log_dir, warmup, duration, monitor=True))
    ratios = np.array(with_monitor) / np.array(without)
    return {"without": summarize(without), "with": summarize(with_monitor),
            "ratio": summarize(ratios)}


def table_rows(report: dict) -> list[Row]:
    """One row: loop rate with the monitor against without it."""
    ratio = report["ratio"]["median"]
    return [Row("monitor", "loop steps/s with the monitor (sink save, plant/trace; worst "
                f"round {report['ratio']['min']:.2f}x)", format_spread(report["with"], ".0f"),
                f"without: {format_spread(report['without'], '.0f')}", ratio,
                f">= {1 - COST_GOAL:g}x", ratio >= 1 - COST_GOAL)]


def format_table(report: dict) -> str:
    return "\n".join(f"{r.section}: {r.figure}: {r.value} vs {r.baseline}" for r in
                     table_rows(report))
