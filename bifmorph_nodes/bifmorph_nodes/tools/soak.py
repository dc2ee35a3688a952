"""``make soak``: repeated sweeps for a set time; memory growth and loop-rate drift.

Run ``python -m bifmorph_nodes.tools.soak [--minutes 30] [--output-dir out/soak]``
(``make soak ARGS="--minutes 30"``; not part of ``make test``).

Starts plant, controller and scheduler (installed defaults, ``b_values =
[0.0]``) as long-lived processes on a private ROS domain and keeps them
sweeping: whenever the scheduler reports done (or aborted) it is reset, and
its autostart begins the next sweep at the next sample. Every
``--sample-period`` seconds the resident memory (RSS, psutil, with any child
processes) of every node is recorded; the plant's ``plant/status`` gives
steps per wall second in fixed bins (one minute for runs of six minutes or
more). To say whose a rate drift is, every sample also records each node's
CPU time (so its CPU microseconds per loop step) and the machine's busy CPU
time (psutil, all processes); what the rest of the machine uses is the busy
time less the nodes' and this process's.

Verdict, per series after a warm-up (the first 20 % of the run, at most two
minutes): a least-squares line; the trend (slope x analysed duration) counts
as growth or drift only if it exceeds twice the residual standard deviation
(the series' own noise), three standard errors of the slope, and 1 % of the
series' mean.
A rate drift is the nodes' when some node's CPU per step rises with it (or
nothing explains it); it is the machine's when the nodes' CPU per step stays
flat while the other processes' CPU use rises (the shared cores).
Exit code 0 when no memory grows and no drift is the nodes', 1 otherwise.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import psutil

from .bench.report import machine_info, machine_line
from .bench.ros_loop import private_domain
from .testing import NodeProcess

#: The long-lived nodes of a soak, in start order (the plant last: lockstep
#: starts at its first sample, which controller and scheduler must see).
SOAK_NODES = ("controller", "scheduler", "plant")
#: Fraction of the run discarded as warm-up (imports, caches, first sweep).
WARMUP_FRACTION = 0.2
#: Longest warm-up, seconds.
MAX_WARMUP = 120.0
#: A trend counts only above this many residual standard deviations ...
NOISE_FACTOR = 2.0
#: ... and this many standard errors of the fitted slope.
SLOPE_SIGMAS = 3.0
#: ... and this fraction of the series' mean: RSS is steady to a few pages, so
#: a statistically clear 50 kB is no leak (1 % of ~140 MB is 1.4 MB).
RELATIVE_FLOOR = 0.01
#: Change in the other processes' CPU use (cores) below which it explains nothing:
#: their mean is near zero on a quiet machine, so the relative floor cannot serve.
OTHERS_FLOOR = 0.05
#: Rate bins: one minute, or a sixth of a short run.
RATE_BIN = 60.0


@dataclass(frozen=True)
class Trend:
    """A least-squares line through one series and whether it rises beyond its noise."""

    slope_per_minute: float
    change: float
    residual_std: float
    slope_stderr_per_minute: float
    points: int
    significant: bool

    @classmethod
    def fit(cls, minutes: np.ndarray, values: np.ndarray) -> Trend:
        """Fit ``values`` against ``minutes`` (at least 3 points)."""
        if minutes.size < 3:
            return cls(math.nan, math.nan, math.nan, math.nan, int(minutes.size), False)
        slope, intercept = np.polyfit(minutes, values, 1)
        residual = values - (slope * minutes + intercept)
        dof = max(minutes.size - 2, 1)
        sigma = float(np.sqrt(residual @ residual / dof))
        spread = float(np.sum((minutes - minutes.mean()) ** 2))
        stderr = sigma / math.sqrt(spread) if spread > 0 else math.inf
        change = float(slope * (minutes[-1] - minutes[0]))
        significant = (abs(change) > NOISE_FACTOR * sigma
                       and abs(slope) > SLOPE_SIGMAS * stderr
                       and abs(change) > RELATIVE_FLOOR * abs(float(values.mean())))
        return cls(float(slope), change, sigma, stderr, int(minutes.size), bool(significant))


def _tree_usage(process: psutil.Process) -> tuple[int, float]:
    """``(RSS bytes, CPU seconds)`` of a process with its children."""
    try:
        members = [process, *process.children(recursive=True)]
    except psutil.NoSuchProcess:
        return 0, 0.0
    rss, cpu = 0, 0.0
    for member in members:
        try:
            with member.oneshot():
                rss += member.memory_info().rss
                times = member.cpu_times()
        except psutil.NoSuchProcess:
            continue
        cpu += times.user + times.system
    return rss, cpu


def _machine_busy() -> float:
    """CPU seconds the whole machine has spent busy (all cores, all processes)."""
    times = psutil.cpu_times()
    return sum(times) - times.idle - getattr(times, "iowait", 0.0)


def _cpu_series(samples: list[dict]) -> dict[str, np.ndarray]:
    """Per sample interval: each node's CPU us per step, the others' CPU (cores)."""
    t = np.array([s["t"] for s in samples])
    steps = np.diff(np.array([s["step"] for s in samples], dtype=float))
    moved = steps > 0
    series = {"minute": (t[1:] / 60)[moved]}
    nodes = 0.0
    for name in SOAK_NODES:
        cpu = np.diff(np.array([s[f"{name}_cpu"] for s in samples]))
        nodes = nodes + cpu
        series[name] = (cpu / np.where(moved, steps, 1) * 1e6)[moved]
    others = np.diff(np.array([s["machine_busy"] - s["soak_cpu"] for s in samples])) - nodes
    series["others"] = (others / np.diff(t))[moved]
    return series


class _Watcher:
    """Plant status, scheduler phase and boundary points; resets finished sweeps."""

    def __init__(self, domain_id: int):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions

        from bifmorph_msgs.msg import BoundaryPoint, PlantStatus, SchedulerStatus
        from bifmorph_msgs.srv import ResetSweep

        from ..ros import topics

        self._final = (SchedulerStatus.PHASE_DONE, SchedulerStatus.PHASE_ABORTED)
        self._aborted = SchedulerStatus.PHASE_ABORTED
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("bifmorph_soak", context=self.context,
                                      start_parameter_services=False)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.status: list[tuple[float, int]] = []
        self.points: list[float] = []
        self.sweeps = self.aborted = 0
        self.faults: list[str] = []
        self._phase = None
        self._reset_future = None
        self._reset = self.node.create_client(ResetSweep, topics.RESET_SWEEP)
        self._reset_request = ResetSweep.Request()
        n = self.node
        n.create_subscription(PlantStatus, topics.PLANT_STATUS, self._on_plant, topics.LATCHED_QOS)
        n.create_subscription(SchedulerStatus, topics.SCHEDULER_STATUS, self._on_phase,
                              topics.LATCHED_QOS)
        n.create_subscription(BoundaryPoint, topics.BOUNDARY, self._on_point, topics.BOUNDARY_QOS)

    def _on_plant(self, msg) -> None:
        self.status.append((time.monotonic(), msg.step))
        if msg.fault and (not self.faults or self.faults[-1] != msg.fault):
            self.faults.append(msg.fault)

    def _on_point(self, msg) -> None:
        self.points.append(msg.a)

    def _on_phase(self, msg) -> None:
        finished = msg.phase in self._final and self._phase not in self._final
        self._phase = msg.phase
        if finished and self._reset_future is None:
            self.sweeps += 1
            self.aborted += msg.phase == self._aborted
            self._reset_future = self._reset.call_async(self._reset_request)

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            self.executor.spin_once(timeout_sec=min(left, 0.1))
            if self._reset_future is not None and self._reset_future.done():
                self._reset_future = None

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()


def drift_owner(rate: Trend, cpu: dict[str, Trend]) -> str:
    """Whose a loop-rate trend is: ``none``, ``machine`` or ``nodes``.

    ``cpu`` holds each node's CPU-per-step trend and ``others``, the rest of
    the machine's CPU use. The machine's when no node's cost per step rises
    and the others' CPU use moved against the rate; otherwise the nodes'.
    """
    if not rate.significant:
        return "none"
    nodes_cost_rises = any(t.significant and t.change > 0
                           for name, t in cpu.items() if name != "others")
    others = cpu["others"]
    machine_explains = (others.significant and abs(others.change) > OTHERS_FLOOR
                        and others.change * rate.change < 0)
    return "machine" if machine_explains and not nodes_cost_rises else "nodes"


def _node_processes(domain_id: int, log_dir: Path) -> list[NodeProcess]:
    from .launcher import config_path

    return [NodeProcess(name, params_file=config_path("bifmorph.yaml"),
                        params={"scheduler:b_values": [0.0]} if name == "scheduler" else None,
                        domain_id=domain_id, log_path=log_dir / f"{name}.log")
            for name in SOAK_NODES]


def _rate_bins(status: list[tuple[float, int]], start: float, end: float) -> list[dict]:
    """Steps per wall second in consecutive bins (each from the status inside it)."""
    width = RATE_BIN if end - start >= 6 * RATE_BIN else (end - start) / 6
    wall = np.array([s[0] for s in status])
    steps = np.array([s[1] for s in status], dtype=float)
    bins = []
    edge = start
    while edge + width <= end + 1e-9:
        inside = (wall >= edge) & (wall < edge + width)
        if inside.sum() >= 3:
            slope = np.polyfit(wall[inside] - edge, steps[inside], 1)[0]
            bins.append({"minute": (edge + width / 2 - start) / 60, "steps_per_second":
                         float(slope)})
        edge += width
    return bins


def soak(minutes: float, sample_period: float, log_dir: Path, progress=print) -> dict:
    """Run the soak for ``minutes`` and return the samples and verdicts."""
    duration = minutes * 60.0
    with private_domain() as domain_id:
        watcher = _Watcher(domain_id)
        processes = _node_processes(domain_id, log_dir)
        try:
            for process, name in zip(processes, SOAK_NODES, strict=True):
                process.start()
                process.wait_for_graph(name)
            handles = {name: psutil.Process(p.pid) for name, p in zip(SOAK_NODES, processes,
                                                                       strict=True)}
            this = psutil.Process()
            start = time.monotonic()
            samples = []
            while (now := time.monotonic()) - start < duration:
                dead = [n for n, p in zip(SOAK_NODES, processes, strict=True) if not p.running]
                if dead:
                    raise RuntimeError(f"node(s) {dead} exited during the soak; logs in {log_dir}")
                sample = {"t": now - start, "load": os.getloadavg()[0],
                          "step": watcher.status[-1][1] if watcher.status else 0,
                          "machine_busy": _machine_busy(), "soak_cpu": sum(this.cpu_times()[:2])}
                for name, handle in handles.items():
                    rss, cpu = _tree_usage(handle)
                    sample[name], sample[f"{name}_cpu"] = rss / 1e6, cpu
                samples.append(sample)
                if len(samples) % max(1, round(60 / sample_period)) == 1:
                    progress(f"[soak {(now - start) / 60:5.1f} min] step {sample['step']}, "
                             f"{watcher.sweeps} sweeps, {len(watcher.points)} points, RSS "
                             + ", ".join(f"{n} {samples[-1][n]:.0f} MB" for n in SOAK_NODES))
                watcher.spin_for(min(sample_period, max(0.0, duration - (now - start))))
            end = time.monotonic()
        finally:
            for process in reversed(processes):
                process.close()
            watcher.close()
    warmup = min(WARMUP_FRACTION * duration, MAX_WARMUP)
    kept = [s for s in samples if s["t"] >= warmup]
    minutes_axis = np.array([s["t"] / 60 for s in kept])
    memory = {n: Trend.fit(minutes_axis, np.array([s[n] for s in kept])) for n in SOAK_NODES}
    bins = _rate_bins(watcher.status, start + warmup, end)
    rate_trend = Trend.fit(np.array([b["minute"] for b in bins]) + warmup / 60,
                           np.array([b["steps_per_second"] for b in bins]))
    cpu = _cpu_series(kept)
    cpu_trends = {name: Trend.fit(cpu["minute"], values) for name, values in cpu.items()
                  if name != "minute"}
    steps = [s for t, s in watcher.status if t >= start]
    return {
        "minutes": minutes, "sample_period_s": sample_period, "warmup_s": warmup,
        "sweeps": watcher.sweeps, "aborted_sweeps": watcher.aborted,
        "points": watcher.points, "plant_faults": watcher.faults,
        "steps": (steps[-1] - steps[0]) if steps else 0,
        "rss_mb": samples, "memory": {n: t.__dict__ for n, t in memory.items()},
        "rate_bins": bins, "rate": rate_trend.__dict__,
        # shown beside the rest, for the reader; the attribution uses the CPU series
        "load": Trend.fit(minutes_axis, np.array([s["load"] for s in kept])).__dict__,
        # per sample interval: each node's CPU us per step, the others' CPU in cores
        "cpu_series": {name: values.tolist() for name, values in cpu.items()},
        "cpu": {n: t.__dict__ for n, t in cpu_trends.items()},
        "growth": any(t.significant and t.change > 0 for t in memory.values()),
        "drift": rate_trend.significant, "drift_owner": drift_owner(rate_trend, cpu_trends),
    }


def format_report(report: dict, machine: dict) -> str:
    """The soak's result as Markdown (also readable as text)."""
    lines = [f"# Soak: {report['minutes']:g} min of repeated b = 0 sweeps", "",
             f"{report['sweeps']} sweeps finished ({report['aborted_sweeps']} aborted), "
             f"{len(report['points'])} boundary points, {report['steps']} steps, "
             f"{len(report['plant_faults'])} plant faults; warm-up {report['warmup_s']:.0f} s "
             "excluded.", ""]
    if report["points"]:
        a = np.array(report["points"])
        lines += [f"Boundary point a over the sweeps: {a.mean():.4f} (spread "
                  f"{a.max() - a.min():.2e})", ""]
    lines += ["| series | first | last | slope /min | change over run | residual std | "
              "verdict |", "|---|---|---|---|---|---|---|"]
    kept = [s for s in report["rss_mb"] if s["t"] >= report["warmup_s"]] or report["rss_mb"]
    for name, trend in report["memory"].items():
        verdict = "GROWS" if trend["significant"] and trend["change"] > 0 else \
            "no growth beyond noise"
        lines.append(f"| {name} RSS (MB) | {kept[0][name]:.1f} | {kept[-1][name]:.1f} | "
                     f"{trend['slope_per_minute']:+.3f} | {trend['change']:+.2f} | "
                     f"{trend['residual_std']:.2f} | {verdict} |")
    rate, bins = report["rate"], report["rate_bins"]
    if bins:
        lines.append(f"| loop steps/s | {bins[0]['steps_per_second']:.0f} | "
                     f"{bins[-1]['steps_per_second']:.0f} | {rate['slope_per_minute']:+.2f} | "
                     f"{rate['change']:+.1f} | {rate['residual_std']:.1f} | "
                     f"{'DRIFTS' if rate['significant'] else 'no drift beyond noise'} |")
    for name in (*SOAK_NODES, "others"):
        trend, values = report["cpu"][name], report["cpu_series"][name]
        label = (f"{name} CPU us per step" if name != "others" else
                 "other processes' CPU (cores)")
        rises = trend["significant"] and trend["change"] > 0
        lines.append(f"| {label} | {values[0]:.3g} | {values[-1]:.3g} | "
                     f"{trend['slope_per_minute']:+.3g} | {trend['change']:+.3g} | "
                     f"{trend['residual_std']:.3g} | {'RISES' if rises else 'flat'} |")
    load = report["load"]
    lines.append(f"| load average (1 min) | {kept[0]['load']:.2f} | {kept[-1]['load']:.2f} | "
                 f"{load['slope_per_minute']:+.3f} | {load['change']:+.2f} | "
                 f"{load['residual_std']:.2f} | |")
    owner = {"none": "no loop-rate drift beyond noise",
             "machine": "the loop rate drifts, but the nodes' CPU per step stays flat while "
                        "the other processes' CPU use rises: the machine's drift, not the nodes'",
             "nodes": "the loop rate drifts and it is the nodes' (their CPU per step rises, "
                      "or nothing on the machine explains it)"}[report["drift_owner"]]
    lines += ["", f"Machine: {machine_line(machine)}", "",
              "Verdict: " + ("memory grows beyond noise" if report["growth"] else
                             "no memory growth beyond noise") + "; " + owner + "."]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bifmorph_nodes.tools.soak",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=30.0, help="soak duration (min)")
    parser.add_argument("--sample-period", type=float, default=10.0,
                        help="seconds between RSS samples")
    parser.add_argument("--output-dir", default="out/soak", help="where soak.json/md go")
    args = parser.parse_args(argv)
    if not (args.minutes > 0 and args.sample_period > 0):
        parser.error("--minutes and --sample-period must be positive")
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    output = Path(args.output_dir)
    output.mkdir(parents=True, exist_ok=True)
    log_dir = Path(tempfile.mkdtemp(prefix="soak-logs-", dir=output))
    report = soak(args.minutes, args.sample_period, log_dir)
    machine = machine_info()
    text = format_report(report, machine)
    print(text)
    (output / "soak.json").write_text(json.dumps({"machine": machine, **report}, indent=2))
    (output / "soak.md").write_text(text)
    print(f"wrote {output / 'soak.json'} and {output / 'soak.md'}; node logs in {log_dir}")
    return 1 if report["growth"] or report["drift_owner"] == "nodes" else 0


if __name__ == "__main__":
    sys.exit(main())
