"""Time to a boundary point: the sweep scheduler against the paper's ramp.

Run ``python -m bifmorph_nodes.tools.bench.time_to_boundary [--quick] [--json]``.

Both strategies locate the healthy b = 0 Hopf point of the m = 80 panel
(h = 0.0005) in the same run, on the same ROS-free sampled loop
(:class:`.core.loop.simulation.SampledLoopSimulation`: the plant node's
integrator with the structural stretching, the controller node's logic),
from the same start ``a``, with the same subcritical design:

- ``'margin'``: dwell-and-kick points, the flutter-margin prediction,
  bracketing probes to 0.1 %, the jump as confirmation;
- ``'ramp'``: fixed increments of 0.1 % of ``|a|`` (the same resolution),
  a kick and a fixed wait at each, until the jump.

The figure of merit is simulated time (over ROS in lockstep it is wall time:
~1500 samples per second, DESIGN.md), reported to the point (recovery
excluded, shown apart); the onset bias is against the sampled-loop Hopf
point from the eigenvalue analysis (``boundary.hopf_point`` with
``SampledLoop(h)``). Simulated times are deterministic; wall and CPU seconds
are medians over repeats of the (cheap) margin run, one ramp run.
"""
from __future__ import annotations

import statistics
import time

from ...core.analysis.boundary import hopf_point
from ...core.analysis.stability import SampledLoop
from ...core.interrogation import BoundaryFound, SweepConfig, SweepScheduler, run_sweep
from ...core.loop.feedback import FeedbackLaw
from ...core.loop.simulation import SampledLoopSimulation
from ...core.models.panel import PanelModel, PanelParameters
from .report import bench_main

#: Control period (DESIGN.md default).
PERIOD = 0.0005
#: Relative resolution asked of both strategies (issue 7: within +-0.1 %).
TOLERANCE = 1e-3
#: Where both strategies start, as a fraction of the predicted point: 6 % short
#: (the ramp's cost grows with the distance: ~60 levels, ~40 s of CPU here).
START_FRACTION = 0.94
#: Quick mode starts 3 % short (the ramp's cost is proportional to the distance).
QUICK_START_FRACTION = 0.97
#: Wait at each ramp level (time units): ~50 flutter periods, two e-foldings
#: of the panel's natural decay; the ramp's bias grows as it shortens.
RAMP_DWELL = 10.0
#: Lockstep loop over DDS on this machine, samples per wall second (DESIGN.md).
LOCKSTEP_SAMPLES_PER_SECOND = 1500.0
#: Goals of issue 7: simulated time ratio and the margin strategy's onset bias.
RATIO_GOAL = 10.0
BIAS_GOAL = 1e-3
#: Repeats of the margin run for its wall-time median.
MARGIN_REPEATS = 3
#: Simulated time after which a run is stopped (a ramp from 6 % short needs ~700).
MAX_TIME = 5000.0


def _locate(plant, config: SweepConfig, repeats: int) -> dict:
    walls, cpus = [], []
    for _ in range(repeats):
        sim = SampledLoopSimulation(plant, FeedbackLaw(), PERIOD)
        scheduler = SweepScheduler(config)
        wall, cpu = time.perf_counter(), time.process_time()
        events = run_sweep(scheduler, sim, max_time=MAX_TIME)
        walls.append(time.perf_counter() - wall)
        cpus.append(time.process_time() - cpu)
    points = [e.point for e in events if isinstance(e, BoundaryFound)]
    if not points:
        raise RuntimeError(f"the {config.strategy} sweep found no point ({scheduler.phase})")
    point = points[0]
    return {"strategy": config.strategy, "a": point.a, "a_lower": point.a_lower,
            "a_upper": point.a_upper, "probes": point.probes,
            "sim_time_to_point": point.sim_time, "sim_time_total": sim.time,
            "ros_wall_estimate_s": point.sim_time / PERIOD / LOCKSTEP_SAMPLES_PER_SECOND,
            "amplitude": point.amplitude, "subcritical": point.subcritical,
            "wall_s": statistics.median(walls), "cpu_s": statistics.median(cpus),
            "repeats": repeats}


def run(quick: bool = False) -> dict:
    """Locate the b = 0 point with both strategies; returns rows, ratio and goals.

    Parameters
    ----------
    quick : bool
        Start 3 % short instead of 6 % (the ramp gets ~2x cheaper) and one
        margin repeat.
    """
    plant = PanelModel(PanelParameters())
    predicted = hopf_point(plant, 0.0, SampledLoop(PERIOD)).a
    start = (QUICK_START_FRACTION if quick else START_FRACTION) * predicted
    margin = SweepConfig(b_values=(0.0,), strategy="margin", a_start=start,
                         tolerance=TOLERANCE)
    ramp = SweepConfig(b_values=(0.0,), strategy="ramp", a_start=start,
                       ramp_step=-TOLERANCE * abs(predicted), ramp_dwell=RAMP_DWELL)
    rows = [_locate(plant, margin, 1 if quick else MARGIN_REPEATS), _locate(plant, ramp, 1)]
    for row in rows:
        row["bias"] = row["a"] / predicted - 1.0  # > 0: found past the onset
        row["bracket_holds_prediction"] = row["a_lower"] <= predicted <= row["a_upper"]
    ratio = rows[1]["sim_time_to_point"] / rows[0]["sim_time_to_point"]
    return {
        "quick": quick, "period": PERIOD, "sections": plant.sections,
        "predicted_a": predicted, "start_a": start, "tolerance": TOLERANCE,
        "ramp_dwell": RAMP_DWELL, "rows": rows, "sim_time_ratio": ratio,
        "goals": {f"ratio >= {RATIO_GOAL:g}x": ratio >= RATIO_GOAL,
                  f"margin bias < {BIAS_GOAL:.1%}": abs(rows[0]["bias"]) < BIAS_GOAL},
    }


def format_table(report: dict) -> str:
    """The report as a plain-text table."""
    lines = [f"time to the b = 0 Hopf point (m = {report['sections']}, h = {report['period']:g}, "
             f"predicted a = {report['predicted_a']:.4f}, start a = {report['start_a']:.2f})",
             f"{'strategy':<8} {'a':>10} {'bias':>8} {'probes':>6} {'tau':>8} {'tau+rec':>8} "
             f"{'ROS s':>7} {'wall s':>7} {'cpu s':>7}"]
    for r in report["rows"]:
        lines.append(f"{r['strategy']:<8} {r['a']:>10.4f} {r['bias']:>+8.4%} {r['probes']:>6} "
                     f"{r['sim_time_to_point']:>8.1f} {r['sim_time_total']:>8.1f} "
                     f"{r['ros_wall_estimate_s']:>7.0f} {r['wall_s']:>7.2f} {r['cpu_s']:>7.2f}")
    lines.append(f"ramp / margin simulated time: {report['sim_time_ratio']:.1f}x")
    lines.append("goals: " + ", ".join(f"{k} {'met' if v else 'NOT met'}"
                                       for k, v in report["goals"].items()))
    return "\n".join(lines)


def main(argv=None) -> int:
    return bench_main(__doc__, run, format_table,
                      prog="python -m bifmorph_nodes.tools.bench.time_to_boundary",
                      quick_help="start 3 %% short (~30 s CPU)", argv=argv)


if __name__ == "__main__":
    raise SystemExit(main())
