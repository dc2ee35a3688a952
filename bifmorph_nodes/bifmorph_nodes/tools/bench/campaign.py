"""Campaign throughput: scenarios per CPU-second, and 2 Dask workers against 1.

Run ``python -m bifmorph_nodes.tools.bench.campaign [--quick] [--json]``.

The same random scenarios (h = 0.001, the default damage ranges and noise,
one b each from a 3-value grid) run as a campaign (:mod:`..campaign.runner`)
on a Dask ``LocalCluster`` of 1 worker process and of 2, each into its own
directory. Scenarios per CPU-second is summed over the scenarios' own CPU
time (sweep, prediction, estimate; :func:`..campaign.scenario.run_scenario`).
The speed-up is the wall-time ratio of the two runs on clusters already
started and warmed (one throwaway scenario per worker: the kernel's compile,
the identifier's warm-up), so it measures the scenarios, not the start-up;
the goal (issue 14) is >= 1.7x on 2 cores, which only an otherwise idle
machine can show.
"""
from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from ..campaign.runner import run_campaign
from ..campaign.scenario import run_scenario
from ..campaign.spec import load_spec
from .report import Row, bench_main

#: Scenarios of the full and the quick run (even, so 2 workers can split them).
SCENARIOS, QUICK_SCENARIOS = 8, 4
#: Goal of issue 14 ("Speed"): 2 workers over 1.
SPEEDUP_GOAL = 1.7
#: Control period: the cheaper of the acceptance campaign's two.
PERIOD = 0.001


def _spec(count: int):
    return load_spec({"seed": 1, "b_grid": {"low": -2.0, "high": 2.0, "step": 2.0},
                      "groups": [{"random": count, "control_period": PERIOD, "b_count": 1}]})


def run(quick: bool = False) -> dict:
    """Both runs; their wall times, CPU times and the ratio."""
    from dask.distributed import Client, LocalCluster

    spec = _spec(QUICK_SCENARIOS if quick else SCENARIOS)
    warm_up = _spec(1).scenarios()[0]
    runs = {}
    with tempfile.TemporaryDirectory(prefix="bifmorph-bench-campaign-") as tmp:
        for workers in (1, 2):
            with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                              dashboard_address=None) as cluster, Client(cluster) as client:
                # every worker compiles the kernel and builds its identifier first
                client.run(run_scenario, warm_up, spec.b_grid, spec.max_time)
                runs[workers] = run_campaign(spec, Path(tmp) / f"w{workers}",
                                             scheduler=cluster.scheduler_address,
                                             progress=False)
    one, two = runs[1], runs[2]
    return {"scenarios": one["ran"], "control_period": PERIOD,
            "scenarios_per_cpu_s": one["ran"] / one["cpu_time"],
            "cpu_s_per_scenario": one["cpu_time"] / one["ran"],
            "wall_s": {"1": one["wall_time"], "2": two["wall_time"]},
            "speedup": one["wall_time"] / two["wall_time"]}


def table_rows(report: dict) -> list[Row]:
    """Rows of the bench table."""
    return [
        Row("campaign", f"scenarios per CPU-second (h = {report['control_period']:g}, 1 b, "
            f"{report['scenarios']} scenarios)", f"{report['scenarios_per_cpu_s']:.3f} "
            f"({report['cpu_s_per_scenario']:.1f} s each)"),
        Row("campaign", "2 Dask workers against 1, same scenarios: wall s",
            f"{report['wall_s']['2']:.1f}", f"1 worker: {report['wall_s']['1']:.1f}",
            report["speedup"], f">= {SPEEDUP_GOAL:g}x", report["speedup"] >= SPEEDUP_GOAL),
    ]


def format_table(report: dict) -> str:
    return "\n".join(f"{r.figure}: {r.value}   {r.baseline}   {r.ratio_text}"
                     for r in table_rows(report))


def main(argv=None) -> int:
    return bench_main(__doc__, run, format_table,
                      prog="python -m bifmorph_nodes.tools.bench.campaign",
                      quick_help=f"{QUICK_SCENARIOS} scenarios instead of {SCENARIOS}",
                      argv=argv)


if __name__ == "__main__":
    sys.exit(main())
