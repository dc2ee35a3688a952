"""``bifmorph simulate``: a closed-loop time series from a kicked state.

The continuous loop (the paper's: ``f = law(y)`` implicit in every
trapezoidal step of size ``--period``) or the sampled loop the ROS nodes run
(sensor read at ``t_k``, force from the sample ``k - latency`` held over the
period), from rest plus a kick ``y1 = --kick`` (the panel's first mode).
Writes ``t, y1, y2, force`` at every step or sample to ``--output`` (.csv or
.npz) and prints the final amplitude and frequency of ``y1``.
"""
from __future__ import annotations

import json
import math
from collections import deque
from pathlib import Path

import numpy as np

from ..core.analysis.criticality import kicked_state
from ..core.loop.feedback import FeedbackLaw
from ..core.loop.integrator import ClosedLoopIntegrator
from ..core.loop.simulation import SampledLoopSimulation
from ..core.validation import BifmorphError, ParameterError, require_positive, require_real
from ._common import (
    add_json_argument,
    add_loop_arguments,
    add_model_arguments,
    build_loop,
    build_plant,
    dump_json,
    format_table,
    require_period,
)

#: Fraction of the run, at its end, over which the final amplitude and frequency are taken.
SUMMARY_WINDOW = 0.2
#: Output formats by file suffix.
FORMATS = (".csv", ".npz")


def register(subparsers) -> None:
    parser = subparsers.add_parser("simulate", help="closed-loop time series to a file",
                                   description=__doc__.split("\n\n")[0])
    add_model_arguments(parser)
    add_loop_arguments(parser)
    law = parser.add_argument_group("feedback f = a y1 + b y2 + beta z^3 - gamma z^5")
    law.add_argument("--a", type=float, required=True, help="gain on y1 (w, or x1)")
    law.add_argument("--b", type=float, default=0.0, help="gain on y2 (w', or x2); default 0")
    law.add_argument("--beta", type=float, default=0.0,
                     help="cubic gain (z = y1 for the panel, y2 = x2 for the 2-DOF, as in "
                          "Section 3); default 0. Write negative exponents as --beta=-1e5")
    law.add_argument("--gamma", type=float, default=0.0, help="quintic gain; default 0")
    law.add_argument("--force-limit", type=float, default=math.inf,
                     help="actuator saturation |f| <= limit; default none")
    parser.add_argument("--duration", type=float, default=10.0, metavar="T",
                        help="simulated time (tau); default %(default)s")
    parser.add_argument("--kick", type=float, default=0.01, metavar="K",
                        help="initial y1 at rest (panel: in the first mode); default %(default)s")
    parser.add_argument("--output", type=Path, default=None, metavar="FILE",
                        help="write t, y1, y2, force to FILE.csv or FILE.npz")
    add_json_argument(parser)
    parser.set_defaults(func=run)


def feedback_law(args, model: str) -> FeedbackLaw:
    """The law from ``--a --b --beta --gamma --force-limit`` (cubic on x2 for the 2-DOF)."""
    values = {name: require_real(f"--{name.replace('_', '-')}", getattr(args, name))
              for name in ("a", "b", "beta", "gamma")}
    limit = require_real("--force-limit", args.force_limit, finite=False)
    if not limit > 0:
        raise ParameterError(f"--force-limit must be > 0, got {limit}")
    return FeedbackLaw(**values, force_limit=limit, cubic_output=1 if model == "two-dof" else 0)


def simulate(plant, law: FeedbackLaw, loop, *, period: float, duration: float,
             kick: float) -> tuple[np.ndarray, str | None]:
    """``(record, failure)``: rows ``[t, y1, y2, force]`` and why the run stopped early.

    ``record`` holds the samples before a failure (divergence) if there was one.
    """
    count = int(math.ceil(duration / period - 1e-9))
    record = np.full((count, 4), np.nan)
    record[:, 0] = period * np.arange(count)
    state = kicked_state(plant, kick)
    failure = None
    if not loop.sampled:
        solver = ClosedLoopIntegrator(plant, law, period, state)
        for k in range(count):
            record[k, 1:3] = solver.outputs()
            record[k, 3] = solver.force
            failure = solver.step()
            if failure is not None:
                return record[: k + 1], failure
        return record, None
    sim = SampledLoopSimulation(plant, law, period, hold="integrator")
    sim.reset(state)
    queue = deque([(0.0, 0.0)] * loop.latency)  # samples not yet answered (force 0 before)
    for k in range(count):
        y1, y2 = sim.read()
        queue.append((y1, y2))
        record[k, 1:3] = y1, y2
        try:
            record[k, 3] = sim.advance(*queue.popleft())
        except FloatingPointError as error:
            failure = str(error)
            return record[: k + 1], failure
    return record, failure


def crossing_frequency(t: np.ndarray, y: np.ndarray) -> float:
    """Angular frequency from the upward zero crossings of ``y - mean(y)`` (0 if < 2)."""
    y = y - y.mean()
    up = np.flatnonzero((y[:-1] < 0) & (y[1:] >= 0))
    if up.size < 2:
        return 0.0
    times = t[up] + (t[up + 1] - t[up]) * y[up] / (y[up] - y[up + 1])
    return float(2 * math.pi * (up.size - 1) / (times[-1] - times[0]))


def summarize(record: np.ndarray) -> dict:
    """Final amplitude (max |y1|) and frequency over the last :data:`SUMMARY_WINDOW`."""
    start = int(len(record) * (1 - SUMMARY_WINDOW))
    tail = record[start:]
    finite = tail[np.isfinite(tail[:, 1])]
    return {"samples": len(record), "end_time": float(record[-1, 0]) if len(record) else 0.0,
            "window_start": float(tail[0, 0]) if len(tail) else 0.0,
            "final_amplitude": float(np.max(np.abs(finite[:, 1]), initial=0.0)),
            "frequency": crossing_frequency(finite[:, 0], finite[:, 1]) if len(finite) else 0.0,
            "max_abs_force": float(np.max(np.abs(finite[:, 3]), initial=0.0))}


def write_record(path: Path, record: np.ndarray, metadata: dict) -> None:
    """``t, y1, y2, force`` to .csv (header) or .npz (arrays plus ``metadata`` JSON)."""
    suffix = path.suffix.lower()
    if suffix == ".csv":
        np.savetxt(path, record, delimiter=",", header="t,y1,y2,force", comments="",
                   fmt="%.10g")
    else:
        np.savez(path, t=record[:, 0], y1=record[:, 1], y2=record[:, 2], force=record[:, 3],
                 metadata=json.dumps(metadata))


def run(args) -> int:
    plant, description = build_plant(args)
    loop = build_loop(args)
    period = require_period(args)
    duration = require_positive("--duration", args.duration)
    kick = require_real("--kick", args.kick)
    law = feedback_law(args, description["model"])
    if args.output is not None and args.output.suffix.lower() not in FORMATS:
        raise ParameterError(f"--output must end in .csv or .npz, got {str(args.output)!r}")
    if duration / period > 1e7:
        raise ParameterError(f"--duration / --period must be <= 1e7 steps, got "
                             f"{duration / period:.3g}")
    record, failure = simulate(plant, law, loop, period=period, duration=duration, kick=kick)
    summary = summarize(record)
    result = {"model": description, "loop": loop.describe(),
              "law": {"a": law.a, "b": law.b, "beta": law.beta, "gamma": law.gamma,
                      "force_limit": law.force_limit, "cubic_output": law.cubic_output},
              "period": period, "duration": duration, "kick": kick,
              "diverged": failure is not None, "failure": failure,
              "output": None if args.output is None else str(args.output), **summary}
    if args.output is not None:
        try:
            write_record(args.output, record, result)
        except OSError as error:
            raise BifmorphError(f"cannot write --output {str(args.output)!r}: {error}") from None
    if args.json:
        print(dump_json(result))
        return 0
    print(f"{description['model']} model, {loop.describe()} loop, a = {law.a:g}, "
          f"b = {law.b:g}, beta = {law.beta:g}, gamma = {law.gamma:g}")
    rows = [["samples", summary["samples"]],
            ["simulated time (tau)", f"{summary['end_time']:.6g}"],
            [f"final amplitude max|y1| (t >= {summary['window_start']:.4g})",
             f"{summary['final_amplitude']:.6g}"],
            ["final frequency (rad/tau)", f"{summary['frequency']:.6g}"],
            ["max |force| in the window", f"{summary['max_abs_force']:.6g}"],
            ["diverged", failure or "no"],
            ["output", result["output"] or "-"]]
    print(format_table(["quantity", "value"], rows))
    return 0
