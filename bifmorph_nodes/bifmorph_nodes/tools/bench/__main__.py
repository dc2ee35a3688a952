"""``make bench``: every benchmark against its same-run baseline, one table.

Run ``python -m bifmorph_nodes.tools.bench [--quick] [--output-dir out/bench] [--only NAME]``.

Runs, in order: the integrator against ``solve_ivp`` (:mod:`.integrator`),
the closed loop over ROS against a bare ping-pong (:mod:`.ros_loop`), the
time to a boundary point against the paper's ramp (:mod:`.time_to_boundary`),
the recorder (:mod:`.recorder`), the monitor's cost (:mod:`.monitor`) and
the 2-DOF identification against the Cramer-Rao bound (:mod:`.identification`) and
campaign throughput, 2 Dask workers against 1 (:mod:`.campaign`).
Prints the table and writes ``bench.json`` (with every detail) and
``bench.md`` to the output directory.
A benchmark that fails becomes a row saying so; the others still run.
Full run ~6 minutes here, ``--quick`` ~2.5 (both longer when the cores are
oversubscribed).
"""
from __future__ import annotations

import argparse
import sys
import time
import traceback

from . import campaign, identification, integrator, monitor, recorder, ros_loop, time_to_boundary
from .report import Row, format_text, machine_info, write_report


def integrator_rows(report: dict) -> list[Row]:
    """Rows of :mod:`.integrator`'s report."""
    step80 = next(r for r in report["step_rows"] if r["mode"] == "closed loop" and r["m"] == 80)
    cost = step80["us_per_step"]
    rows = [Row("integrator", f"trapezoid closed loop, m = 80, h = {report['step']:g}: us/step "
                "(CPU)", f"{cost['median']:.1f} (IQR {cost['iqr']:.1f}, n={cost['repeats']})",
                goal=f"<= {integrator.STEP_COST_GOAL:g} us",
                met=cost["median"] <= integrator.STEP_COST_GOAL)]
    matched = next(r for r in report["accuracy_rows"] if r["step"] == report["matched_step"])
    kick_window = report["transient_rows"][0]["window"]
    for method, ratio in report["ratios"].items():
        baseline = (f"{method} rtol {ratio['rtol']:g}"
                    f"{'' if ratio['matched'] else ' (not matched)'}, sparse jac")
        cycle = [r for r in report["ivp_rows"] if r["method"] == method][-1]
        kick = next(r for r in report["transient_rows"] if r["method"] == method)
        # the goal is the regime: stiff modes ringing, which the adaptive
        # solvers' error control resolves; on the settled cycle they have decayed
        for regime, trapezoid, ivp, value, goal in (
                (f"first {kick_window:g} tau after a kick",
                 report["matched_after_kick"]["s_per_time_unit"], kick, ratio["after_kick"],
                 True),
                ("on the settled cycle (no stiff mode ringing)", matched["s_per_time_unit"],
                 cycle, ratio["on_cycle"], False)):
            rows.append(Row(
                "integrator", f"s per tau, {regime} (m = 80), trapezoid h = "
                f"{report['matched_step']:g} (matched accuracy)", f"{trapezoid:.4f}",
                f"{baseline}: {ivp['s_per_time_unit']:.3g}", value,
                f">= {integrator.SPEED_GOAL:g}x" if goal else "",
                value >= integrator.SPEED_GOAL and ratio["matched"] if goal else None))
    scaling = report["scaling"]["closed loop"]
    rows.append(Row("integrator", "cost against m = 40..320: log-log slope",
                    f"{scaling['loglog_slope']:.2f}", goal="~1 (linear)",
                    met=scaling["loglog_slope"] <= 1.2))
    return rows


def time_to_boundary_rows(report: dict) -> list[Row]:
    """Rows of :mod:`.time_to_boundary`'s report."""
    margin, ramp = report["rows"]
    return [
        Row("time to boundary", "margin scheduler: tau to the b = 0 point (+-0.1 %)",
            f"{margin['sim_time_to_point']:.1f} tau (simulated in {margin['wall_s']:.1f} s)",
            f"ramp: {ramp['sim_time_to_point']:.1f} tau", report["sim_time_ratio"],
            f">= {time_to_boundary.RATIO_GOAL:g}x",
            report["sim_time_ratio"] >= time_to_boundary.RATIO_GOAL),
        Row("time to boundary", "margin scheduler: onset bias",
            f"{margin['bias']:+.3%}", f"ramp {ramp['bias']:+.3%}", goal="|bias| < 0.1 %",
            met=abs(margin["bias"]) < time_to_boundary.BIAS_GOAL),
    ]


#: name -> (run(quick) -> report, report -> rows, plain-text formatter)
BENCHES = {
    "integrator": (integrator.run, integrator_rows, integrator.format_table),
    "ros_loop": (ros_loop.run, ros_loop.table_rows, ros_loop.format_table),
    "time_to_boundary": (time_to_boundary.run, time_to_boundary_rows,
                         time_to_boundary.format_table),
    "recorder": (recorder.run, recorder.table_rows, recorder.format_table),
    "monitor": (monitor.run, monitor.table_rows, monitor.format_table),
    "identification": (identification.run, identification.table_rows,
                       identification.format_table),
    "campaign": (campaign.run, campaign.table_rows, campaign.format_table),
}


def _notes(details: dict) -> list[str]:
    notes = ["Every ratio compares with a baseline measured in the same run (larger is better);"
             " values are medians with [min-max] over n repeats."]
    loop = details.get("ros_loop")
    if isinstance(loop, dict) and "profile" in loop:
        notes.append("ROS loop, where a step goes (in-process perf_counter profile, one run): "
                     + ros_loop.limit_summary(loop) + ".")
        notes.append("ROS loop: the plant and the controller publish and take the loop's two "
                     "topics serialized (bifmorph_nodes/ros/wire.py), which the bare rclpy "
                     "ping-pong does not; the like-for-like row compares with a ping-pong "
                     "that does.")
    return notes


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bifmorph_nodes.tools.bench",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="short runs (< 3 minutes)")
    parser.add_argument("--output-dir", default="out/bench", help="where bench.json/md go")
    parser.add_argument("--only", action="append", choices=tuple(BENCHES),
                        help="run only this benchmark (repeatable)")
    args = parser.parse_args(argv)
    rows, details, started = [], {}, time.monotonic()
    for name, (run, to_rows, formatter) in BENCHES.items():
        if args.only and name not in args.only:
            continue
        print(f"== {name} ...", file=sys.stderr, flush=True)
        begun = time.monotonic()
        try:
            report = run(quick=args.quick)
        except Exception as error:  # noqa: BLE001 - one failed bench must not lose the others
            traceback.print_exc()
            details[name] = {"error": f"{type(error).__name__}: {error}"}
            rows.append(Row(name, "FAILED", f"{type(error).__name__}: {error}"[:120]))
            continue
        report["bench_wall_s"] = time.monotonic() - begun
        details[name] = report
        print(formatter(report), file=sys.stderr, flush=True)
        print(f"   ({report['bench_wall_s']:.0f} s)", file=sys.stderr, flush=True)
        rows.extend(to_rows(report))
    details["total_wall_s"] = time.monotonic() - started
    details["quick"] = args.quick
    machine = machine_info()
    notes = _notes(details) + [f"{'Quick' if args.quick else 'Full'} run, "
                               f"{details['total_wall_s']:.0f} s."]
    print(format_text(rows, machine))
    json_path, md_path = write_report(args.output_dir, rows, machine, details, notes)
    print(f"\nwrote {json_path} and {md_path}")
    return 1 if any(r.figure == "FAILED" for r in rows) else 0


if __name__ == "__main__":
    sys.exit(main())
