"""``bifmorph demo``: interrogate a healthy and a damaged panel end to end, then map damage.

Starts the whole node set (plant, controller, scheduler, detector, recorder,
monitor) as separate processes for each scenario, sweeps the Hopf boundary
at a few ``b``, and prints the measured boundary points beside the core's
prediction for the same sampled loop, then the damage estimates beside the
truth. Writes ``summary.json`` and, per scenario, the node logs, a bag and a
Rerun ``.rrd`` into the output directory. The damaged runs use the healthy
run's points as the measured baseline of the model-less estimate.

A damaged run is a shipped scenario (``--scenario``, a ``config/scenario_<name>.yaml``)
or any damage (``--damage X:WIDTH:LEVEL``, repeatable: one panel with every region),
handed to the plant as its ``damage_*`` parameters.

Then a planned multi-station interrogation maps the damage over the whole
panel (:mod:`._demo_map`): the shipped plan, or ``--plan FILE``, of 10 % at
x = 1/4 and the paper's multiple case; ``--map-only`` runs just that part,
``--no-map`` just the single-station one.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import time
from pathlib import Path

from ..core.analysis.boundary import hopf_point
from ..core.analysis.stability import SampledLoop
from ..core.models.panel import DamageRegion, PanelModel, PanelParameters
from ..core.validation import ParameterError, require_positive, require_sorted_finite
from ..tools.scenarios import HEALTHY, installed_config_dir, scenario_damage, scenario_file
from . import _demo_map as demo_map
from ._common import parse_damage

#: Damaged scenario of a demo given neither ``--scenario`` nor ``--damage``.
DEFAULT_SCENARIO = "mid10"
#: Name of the run with the ``--damage`` regions (its directory in the output).
DAMAGE_RUN = "damage"
#: b values of the demo: two points either side of b = 0 locate a mid-panel damage.
DEFAULT_B_VALUES = (-2.0, 2.0)
#: The demo's control period: twice the default 0.0005 (the sampled point moves
#: 1.33 % instead of 0.37 % from the continuous one, and the prediction below
#: is for this loop), so that two scenarios fit in a few minutes.
DEMO_PERIOD = 0.001


def register(subparsers) -> None:
    parser = subparsers.add_parser("demo", help="interrogate a healthy and a damaged panel "
                                   "over ROS 2, map damage with a planned multi-station "
                                   "interrogation, and compare with the truth",
                                   description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", action="append", type=_scenario_argument,
                        help="damaged scenario to run after the healthy one: a "
                             "config/scenario_<name>.yaml (repeatable; default: "
                             f"{DEFAULT_SCENARIO} unless --damage is given)")
    parser.add_argument("--damage", action="append", type=_damage_argument,
                        metavar="X:WIDTH:LEVEL",
                        help="also run a panel with stiffness loss LEVEL in [0, 1) over WIDTH "
                             "centred at X (fractions of the length; repeatable: one run with "
                             "every region; the paper's one section is 0.0125)")
    parser.add_argument("--b", dest="b_values", type=float, nargs="+",
                        default=list(DEFAULT_B_VALUES), help="b values of the sweep")
    parser.add_argument("--period", type=float, default=DEMO_PERIOD,
                        help="control period h (tau)")
    parser.add_argument("--output-dir", type=Path, default=Path("out/demo"))
    parser.add_argument("--without", action="append", default=[],
                        choices=("recorder", "monitor"), help="leave a node out")
    parser.add_argument("--timeout", type=float, default=900.0,
                        help="wall seconds allowed per scenario")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    part = parser.add_mutually_exclusive_group()
    part.add_argument("--map-only", action="store_true",
                      help="run only the planned multi-station damage map")
    part.add_argument("--no-map", action="store_true",
                      help="run only the paper's single-station interrogation")
    parser.add_argument("--plan", type=_plan_argument, default=None, metavar="FILE",
                        help="plan of the damage map: a parameter file written by "
                             f"`bifmorph plan` (default: the shipped config/{demo_map.DEMO_PLAN})")
    parser.add_argument("--map-scenario", action="append", type=_map_scenario_argument,
                        help="scenario of a map run (repeatable; default: "
                             f"{', '.join(demo_map.MAP_SCENARIOS)})")
    parser.set_defaults(func=run)


def _plan_argument(text: str) -> Path:
    try:
        demo_map.read_plan(Path(text))
    except ParameterError as error:
        raise argparse.ArgumentTypeError(str(error).removeprefix("--plan: ")) from None
    return Path(text)


def _map_scenario_argument(text: str) -> str:
    try:
        return demo_map.check_scenario(text)
    except ParameterError as error:
        raise argparse.ArgumentTypeError(str(error).removeprefix("--map-scenario: ")) from None


def _scenario_argument(text: str) -> str:
    try:
        scenario_file(text, installed_config_dir(), argument="--scenario")
    except ParameterError as error:
        raise argparse.ArgumentTypeError(str(error).removeprefix("--scenario: ")) from None
    return text


def _damage_argument(text: str) -> DamageRegion:
    try:
        return parse_damage(text)
    except ParameterError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def damaged_runs(args) -> dict[str, tuple[DamageRegion, ...]]:
    """The damaged runs after the healthy one: name -> the panel's damage regions."""
    config = installed_config_dir()
    names = args.scenario or ([] if args.damage else [DEFAULT_SCENARIO])
    runs = {name: scenario_damage(name, config) for name in names if name != HEALTHY}
    if args.damage:
        runs[DAMAGE_RUN] = tuple(args.damage)
    return runs


def damage_overrides(damage: tuple[DamageRegion, ...]) -> dict:
    """Plant parameters that give the panel ``damage`` (on top of any scenario file)."""
    return {"plant.scenario": DAMAGE_RUN,
            "plant.damage_locations": [r.location for r in damage],
            "plant.damage_widths": [r.width for r in damage],
            "plant.damage_levels": [r.level for r in damage]}


def predicted_points(damage: tuple[DamageRegion, ...], b_values, period: float) -> list[float]:
    """The core's Hopf ``a`` for the run's true panel and the same sampled loop.

    The same loop means the plant node's own discrete map (one trapezoidal
    step per sample, zero-order hold); it differs from the exact hold by
    0.016 % at h = 0.001.
    """
    model = PanelModel(PanelParameters(damage=tuple(damage)))
    loop = SampledLoop(period, hold="integrator")
    return [hopf_point(model, b, loop).a for b in b_values]


def run(args) -> int:
    b_values = list(require_sorted_finite("--b", args.b_values))
    period = require_positive("--period", args.period)
    runs = {} if args.map_only else {HEALTHY: (), **damaged_runs(args)}
    map_runs = {} if args.no_map else demo_map.map_truths(
        args.map_scenario or demo_map.MAP_SCENARIOS)
    plan_file = args.plan or demo_map.default_plan()
    plan = demo_map.read_plan(plan_file)
    from ..tools.session import run_interrogation

    out = args.output_dir.resolve()
    out.mkdir(parents=True, exist_ok=True)
    domain_id = int(os.environ.get("ROS_DOMAIN_ID", "0") or 0)
    summary = {"b_values": b_values, "control_period": period, "scenarios": {}, "maps": {}}
    started = time.monotonic()
    baseline_file = out / "healthy" / "points.json"
    for scenario, truth in runs.items():
        run_dir = out / scenario
        overrides = {
            "scheduler.b_values": b_values,
            "plant.control_period": period, "monitor.control_period": period,
            "recorder.bag_name": str(run_dir / "bag"),
            "monitor.path": str(run_dir / "monitor.rrd"),
        }
        if scenario != HEALTHY:
            overrides["detector.baseline_file"] = str(baseline_file)
        # a --damage run is the healthy files with the plant's damage overridden
        scenario_name = scenario
        if scenario == DAMAGE_RUN:
            overrides.update(damage_overrides(truth))
            scenario_name = HEALTHY
        print(f"\n== {scenario}: sweeping b = {b_values} at h = {period:g} ==", flush=True)
        result = run_interrogation(scenario_name, overrides=overrides, without=args.without,
                                   output_dir=run_dir, timeout=args.timeout,
                                   domain_id=domain_id, progress=_progress(scenario))
        predicted = predicted_points(truth, b_values, period)
        entry = {**result.to_dict(), "scenario": scenario}
        entry["truth"] = [{"location": r.location, "width": r.width, "level": r.level}
                          for r in truth]
        entry["predicted_a"] = dict(zip(map(str, b_values), predicted, strict=True))
        write_points(run_dir / "points.json", result.points)
        summary["scenarios"][scenario] = entry
        if result.phase != "done" or len(result.points) != len(b_values):
            print(f"!! {scenario}: the sweep ended '{result.phase}' with "
                  f"{len(result.points)} of {len(b_values)} points", flush=True)
        for method, reason in result.failed_estimates.items():
            print(f"!! {scenario}: the detector's {method} estimate failed: {reason}",
                  flush=True)
        entry["failed_estimates"] = result.failed_estimates
    if map_runs:
        shown = f"config/{demo_map.DEMO_PLAN}" if args.plan is None else str(plan_file)
        summary["plan"] = {"file": shown, "points": len(plan["scheduler.b_values"]),
                           "stations": sorted(set(plan["scheduler.stations"])),
                           "parameters": plan}
    for scenario, truth in map_runs.items():
        name = demo_map.map_run_name(scenario)
        run_dir = out / name
        overrides = {**plan, "plant.control_period": period, "monitor.control_period": period,
                     "recorder.bag_name": str(run_dir / "bag"),
                     "monitor.path": str(run_dir / "monitor.rrd"),
                     **demo_map.truth_overrides(truth)}
        print(f"\n== {name}: planned interrogation, {summary['plan']['points']} points at "
              f"stations {summary['plan']['stations']} (h = {period:g}) ==", flush=True)
        result = run_interrogation(scenario, overrides=overrides, without=args.without,
                                   output_dir=run_dir, timeout=args.timeout,
                                   domain_id=domain_id, progress=_progress(name),
                                   expect_map=True)
        write_points(run_dir / "points.json", result.points)
        entry = {**demo_map.map_entry(result, truth), "scenario": scenario}
        summary["maps"][name] = entry
        if entry["failure"]:
            print(f"!! {name}: {entry['failure']}", flush=True)
    summary["wall_time"] = time.monotonic() - started
    (out / "summary.json").write_text(json.dumps(summary, indent=1, default=_json_default))
    if args.json:
        print(json.dumps(summary, indent=1, default=_json_default))
    else:
        print(format_summary(summary, out))
    complete = all(s["phase"] == "done" and len(s["points"]) == len(b_values)
                   and not s["failed_estimates"] for s in summary["scenarios"].values())
    return 0 if complete and not any(m["failure"] for m in summary["maps"].values()) else 1


def write_points(path: Path, points: list[dict]) -> None:
    """``points.json``: a run's boundary points (``BoundaryPoint`` fields, strict JSON).

    Read by ``bifmorph identify --points`` and the detector's ``baseline_file``;
    NaN (e.g. a ramp point's ``confidence_level``) is written as null.
    """
    def strict(value):
        return None if isinstance(value, float) and not math.isfinite(value) else value

    rows = [{key: strict(value) for key, value in point.items()} for point in points]
    path.write_text(json.dumps({"points": rows}, indent=1, allow_nan=False))


def _progress(scenario: str):
    return lambda message: print(f"[{scenario}] {message}", flush=True)


def _json_default(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return str(value)


def format_summary(summary: dict, out: Path) -> str:
    """The demo's tables: boundary points vs prediction, estimates vs truth, the maps."""
    lines = format_single_station(summary) if summary["scenarios"] else []
    if summary.get("maps"):
        lines.append(demo_map.format_maps(summary))
    runs = {**summary["scenarios"], **summary.get("maps", {})}
    lines += ["", "Loop speed: " + ", ".join(
        f"{name} {entry['steps_per_second']:.0f} samples/s" for name, entry in runs.items()),
        f"Total {summary['wall_time']:.0f} s. Outputs in {out}: summary.json and per "
        "run the node logs, bag/ (MCAP) and monitor.rrd (open with `rerun`)."]
    return "\n".join(lines)


def format_single_station(summary: dict) -> list[str]:
    """Boundary points vs prediction and estimates vs truth of the single-station runs."""
    lines = ["", "Boundary points (sampled loop, h = "
             f"{summary['control_period']:g}): measured vs the core's prediction", "",
             f"{'scenario':<10} {'b':>6} {'measured a':>11} {'95% interval':>22} "
             f"{'predicted a':>11} {'error':>8} {'shift vs healthy':>17}"]
    healthy = {p["b"]: p["a"] for p in summary["scenarios"].get("healthy", {}).get("points", [])}
    for name, entry in summary["scenarios"].items():
        for p in entry["points"]:
            predicted = entry["predicted_a"].get(str(p["b"]), math.nan)
            error = (p["a"] - predicted) / abs(predicted)
            shift = ((p["a"] - healthy[p["b"]]) / abs(healthy[p["b"]])
                     if name != "healthy" and p["b"] in healthy else math.nan)
            lines.append(f"{name:<10} {p['b']:>6g} {p['a']:>11.3f} "
                         f"[{p['a_lower']:>9.3f}, {p['a_upper']:>9.3f}] {predicted:>11.3f} "
                         f"{error:>+8.3%} {shift:>+17.2%}".replace("+nan%", "   - "))
    lines += ["", "Damage estimates vs truth", "",
              f"{'scenario':<10} {'truth':<18} {'method':<12} {'detected':<9} "
              f"{'location':<15} {'level':<15} summary"]
    for name, entry in summary["scenarios"].items():
        truth_text = " + ".join(f"{r['level']:.0%} at x={r['location']:g}"
                                for r in entry["truth"]) or "none"
        for method, e in sorted(entry["estimates"].items()):
            location = "-" if not math.isfinite(e["best_location"]) or method == "model-less" \
                else f"{e['best_location']:.3f}±{e['best_location_std']:.3f}"
            level = "-" if not math.isfinite(e["best_level"]) \
                else f"{e['best_level']:.3f}±{e['best_level_std']:.3f}"
            detected = "FAILED" if method in entry["failed_estimates"] else \
                str(e["damage_detected"])
            lines.append(f"{name:<10} {truth_text:<18} {method:<12} "
                         f"{detected:<9} {location:<15} {level:<15} "
                         f"{e['summary']}")
    return lines

