"""The closed loop over ROS: plant + controller in lockstep against a bare rclpy ping-pong.

Run ``python -m bifmorph_nodes.tools.bench.ros_loop [--quick] [--json]``.

Every measurement starts its own processes on a private ROS domain
(:class:`testing.NodeProcess`):

- ``loop``: the installed ``controller`` and ``plant`` executables, the
  controller at ``a = -400`` (stable, 14 % short of the Hopf point) and the
  plant with sensor noise 1e-3, so the panel is never at rest and the
  integrator does a sweep's work per step; steps per second are the slope
  of the plant's ``plant/status`` step against its receive time (one status
  per 100 steps, so the observer costs nothing);
- ``pingpong``: :mod:`.pingpong`, the same messages, topics, QoS and executor
  with nothing else, as a bare rclpy program sends them (message objects):
  the baseline of issue 7;
- ``pingpong, serialized``: the same ping-pong sending the messages' bytes
  as the plant and the controller do (:mod:`..wire`): the like-for-like
  baseline, what the transport alone costs the nodes.

They are interleaved (A B C A B C ...) so load drift on the shared cores
hits all alike; the ratios are taken within each round and reported as
median and range. A separate, shorter run (``profile``) times the plant's
and the controller's callbacks in-process with ``time.perf_counter`` (the
node classes are wrapped in the profiling process only) to say where the
time of a step goes.
"""
from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from ..testing import NodeProcess, NodeProcessError, acquire_domain
from .report import Row, format_spread, summarize

#: Controller gain of the benchmark loop: stable, 14 % short of the b = 0
#: Hopf point (-466, DESIGN.md), where a sweep spends most of its time.
LOOP_GAIN = -400.0
#: Plant sensor noise (W/h) that keeps the loop off the rest state.
LOOP_NOISE = 1e-3
#: Goal of issue 7: the loop at >= 0.8x the bare rclpy ping-pong.
RATIO_GOAL = 0.8
#: The like-for-like baseline's name: the ping-pong on the nodes' wire format.
SERIALIZED_PINGPONG = "pingpong, serialized"


def node_executor() -> str:
    """The executor the nodes spin on (``events`` or ``single``), as node_main picks it.

    The ping-pong baseline uses the same one, so the ratio compares like with like.
    """
    from ...ros.node_main import EXECUTOR_ENV

    return "single" if os.environ.get(EXECUTOR_ENV, "") == "single" else "events"


#: Prefix of the one result line a profiling process prints.
RESULT_MARKER = "BENCH_RESULT "
#: Seconds to wait for a result line or the first status message.
RESULT_TIMEOUT = 60.0
#: Seconds a node may take to show up on the graph: starting Python and rclpy
#: takes ~1 s here when idle, far longer when the two cores are oversubscribed.
GRAPH_TIMEOUT = 45.0
#: Attempts of one measurement (a fresh domain each) before its error stands.
ATTEMPTS = 2


@contextlib.contextmanager
def private_domain() -> Iterator[int]:
    """A ROS domain id held (file lock, shared with the tests) for the duration."""
    domain_id, fd = acquire_domain()
    try:
        yield domain_id
    finally:
        os.close(fd)


def python_module(module: str, *args: str, **kwargs) -> NodeProcess:
    """A :class:`NodeProcess` running ``python -m module args`` with this interpreter."""
    return NodeProcess(sys.executable, arguments=["-m", module, *args], **kwargs)


def loop_processes(domain_id: int, log_dir: Path, *, plant_params: dict | None = None,
                   profile: tuple[float, float] | None = None) -> list[NodeProcess]:
    """Controller and plant processes of the benchmark loop (not started).

    With ``profile = (warmup, duration)`` they run this module's timed nodes.
    """
    controller = {"a": LOOP_GAIN}
    plant = {"sensor_noise": LOOP_NOISE, **(plant_params or {})}
    if profile is not None:
        timing = ["--warmup", str(profile[0]), "--duration", str(profile[1])]
        return [python_module(f"{__package__}.ros_loop", f"profile-{role}", *timing, params=params,
                              domain_id=domain_id, log_path=log_dir / f"profile-{role}.log")
                for role, params in (("controller", controller), ("plant", plant))]
    return [NodeProcess(role, params=params, domain_id=domain_id,
                        log_path=log_dir / f"{role}.log")
            for role, params in (("controller", controller), ("plant", plant))]


def start_loop(processes: list[NodeProcess]) -> None:
    """Start the controller, wait until it listens, then the plant.

    Lockstep starts by itself at the plant's first sample; callers see it
    running from ``plant/status`` (:meth:`StatusProbe.wait_running`).
    """
    controller, plant = processes
    controller.start()
    controller.wait_for_graph("controller", subscribers=["sensor/sample"],
                              publishers=["actuator/command"], timeout=GRAPH_TIMEOUT)
    plant.start()


class StatusProbe:
    """Records ``(wall time, step, sim_time)`` of every ``plant/status`` on a domain."""

    def __init__(self, domain_id: int):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions

        from bifmorph_msgs.msg import PlantStatus

        from ...ros import topics

        self._context = rclpy.Context()
        rclpy.init(context=self._context, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        self._node = rclpy.create_node("bench_status_probe", context=self._context,
                                       start_parameter_services=False, enable_rosout=False)
        self._executor = SingleThreadedExecutor(context=self._context)
        self._executor.add_node(self._node)
        self.records: list[tuple[float, int, float]] = []
        self.last = None
        self._node.create_subscription(PlantStatus, topics.PLANT_STATUS, self._on_status,
                                       topics.LATCHED_QOS)

    def _on_status(self, msg) -> None:
        self.last = msg
        self.records.append((time.monotonic(), msg.step, msg.sim_time))

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            self._executor.spin_once(timeout_sec=min(left, 0.05))

    def wait_running(self, timeout: float = RESULT_TIMEOUT) -> None:
        """Spin until a status shows the loop has moved past step 0."""
        end = time.monotonic() + timeout
        while not (self.records and self.records[-1][1] > 0):
            if time.monotonic() > end:
                raise RuntimeError(f"the plant did not step within {timeout:g} s")
            self._executor.spin_once(timeout_sec=0.05)

    def rate(self, warmup: float, duration: float) -> dict:
        """Steps and tau per wall second over ``duration`` after ``warmup`` (line fits)."""
        self.wait_running()
        self.spin_for(warmup)
        self.records.clear()
        window = [time.time_ns()]
        self.spin_for(duration)
        # a slow loop (oversubscribed cores) gets a longer window: 3 statuses at least
        give_up = time.monotonic() + RESULT_TIMEOUT
        while len(self.records) < 3 and time.monotonic() < give_up:
            self.spin_for(0.1)
        window.append(time.time_ns())
        if len(self.records) < 3:
            raise RuntimeError(f"only {len(self.records)} plant/status messages in "
                               f"{duration:g} s + {RESULT_TIMEOUT:g} s: the loop stalled")
        wall, steps, tau = (np.array(c, dtype=float) for c in zip(*self.records, strict=True))
        return {"steps_per_second": float(np.polyfit(wall - wall[0], steps, 1)[0]),
                "tau_per_second": float(np.polyfit(wall - wall[0], tau, 1)[0]),
                "status_messages": len(self.records), "steps": int(steps[-1] - steps[0]),
                "seconds": float(wall[-1] - wall[0]), "window_ns": window}

    def close(self) -> None:
        self._executor.shutdown()
        self._node.destroy_node()
        self._context.try_shutdown()

    def __enter__(self) -> StatusProbe:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def result_line(process: NodeProcess, timeout: float = RESULT_TIMEOUT) -> dict:
    """Wait for the process's ``BENCH_RESULT {json}`` (or bare JSON) line and parse it."""
    end = time.monotonic() + timeout
    while True:
        exited = not process.running  # looked at before the log: no line is missed
        for line in reversed(process.log().splitlines()):
            if line.startswith(RESULT_MARKER):
                return json.loads(line[len(RESULT_MARKER):])
            if line.startswith("{"):
                return json.loads(line)
        if exited or time.monotonic() > end:
            raise RuntimeError(f"{' '.join(process.command)} printed no result "
                               f"(exit {process.returncode}):\n{process.log()[-2000:]}")
        time.sleep(0.05)


def retried(measurement):
    """``measurement`` retried once on a fresh domain if a process failed to come up."""
    def attempt(*args, **kwargs):
        for remaining in range(ATTEMPTS - 1, -1, -1):
            try:
                return measurement(*args, **kwargs)
            except (NodeProcessError, RuntimeError) as error:
                if not remaining:
                    raise
                print(f"{measurement.__name__}: {str(error).splitlines()[0]}; retrying",
                      file=sys.stderr, flush=True)
    attempt.__name__ = attempt.__qualname__ = measurement.__name__
    attempt.__doc__ = measurement.__doc__
    return attempt


@retried
def measure_loop(log_dir: Path, warmup: float, duration: float,
                 plant_params: dict | None = None) -> dict:
    """Steps per second of plant + controller in lockstep (own processes and domain)."""
    with private_domain() as domain_id, StatusProbe(domain_id) as probe:
        processes = loop_processes(domain_id, log_dir, plant_params=plant_params)
        try:
            start_loop(processes)
            rate = probe.rate(warmup, duration)
            faults = probe.last.fault if probe.last is not None else ""
        finally:
            for process in reversed(processes):
                process.close()
    return {**rate, "fault": faults}


@retried
def measure_pingpong(log_dir: Path, warmup: float, duration: float,
                     wire: str = "messages") -> dict:
    """Round trips per second of the bare ping-pong (own processes and domain).

    On the nodes' executor; ``wire``: ``messages`` (rclpy message objects) or
    ``serialized`` (their bytes, as the nodes send them).
    """
    module = f"{__package__}.pingpong"
    kind = ["--executor", node_executor(), "--wire", wire]
    with private_domain() as domain_id:
        echo = python_module(module, "echo", *kind, domain_id=domain_id,
                             log_path=log_dir / "echo.log")
        ping = python_module(module, "ping", *kind, "--warmup", str(warmup), "--duration",
                             str(duration), domain_id=domain_id, log_path=log_dir / "ping.log")
        try:
            echo.start()
            echo.wait_for_graph("pingpong_echo", subscribers=["sensor/sample"],
                                timeout=GRAPH_TIMEOUT)
            ping.start()
            result = result_line(ping, timeout=RESULT_TIMEOUT + warmup + duration)
        finally:
            ping.close()
            echo.close()
    return {**result, "steps_per_second": result["round_trips_per_second"]}


# -- in-process profile ------------------------------------------------------------------

class _Timer:
    """Accumulates the wall time of calls to one function."""

    def __init__(self):
        self.seconds, self.calls, self.enabled = 0.0, 0, False
        self.seen = 0  # calls, timed or not

    def wrap(self, function):
        def timed(*args, **kwargs):
            self.seen += 1
            if not self.enabled:
                return function(*args, **kwargs)
            start = time.perf_counter()
            try:
                return function(*args, **kwargs)
            finally:
                self.seconds += time.perf_counter() - start
                self.calls += 1
        return timed

    def report(self) -> dict:
        return {"calls": self.calls,
                "us_per_call": self.seconds / self.calls * 1e6 if self.calls else None}


@contextlib.contextmanager
def _spun_node(node_class, ros_args: list[str]):
    """``(node, executor)``: rclpy initialised, ``node_class()`` on the nodes' executor."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from .pingpong import make_executor

    rclpy.init(args=["prog", *ros_args], signal_handler_options=SignalHandlerOptions.NO)
    node = node_class()
    try:
        executor = make_executor(node_executor())  # the executor the nodes spin on
        executor.add_node(node)
        yield node, executor
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def _profile_node(role: str, warmup: float, duration: float, ros_args: list[str]) -> int:
    """Run the plant or controller node with timed callbacks; print one result line."""
    timers = {}

    def timer(name):
        return timers.setdefault(name, _Timer())

    if role == "plant":
        from ...nodes.plant import PlantNode as node_class
        node_class._on_command = timer("callback").wrap(node_class._on_command)
    else:
        from ...nodes.controller import ControllerNode as node_class
        node_class._on_sample = timer("callback").wrap(node_class._on_sample)
    try:
        with _spun_node(node_class, ros_args) as (node, executor):
            if role == "plant":
                node._plant.advance = timer("integrator").wrap(node._plant.advance)
                node._publish_sample = timer("publish (all streams)").wrap(node._publish_sample)
                node._sample_pub.publish = timer("publish sample").wrap(node._sample_pub.publish)
            else:
                node._controller.answer = timer("control law").wrap(node._controller.answer)
                node._publisher.publish = timer("publish command").wrap(node._publisher.publish)
            callback = timers["callback"]
            while callback.seen == 0:  # the loop has not started yet
                executor.spin_once(timeout_sec=0.05)
            end_warmup = time.monotonic() + warmup
            while time.monotonic() < end_warmup:
                executor.spin_once(timeout_sec=0.05)
            for t in timers.values():
                t.seconds, t.calls, t.enabled = 0.0, 0, True
            start = time.perf_counter()
            cpu = time.process_time()
            while time.perf_counter() - start < duration:
                executor.spin_once(timeout_sec=0.05)
            wall = time.perf_counter() - start
            result = {"role": role, "seconds": wall, "cpu_seconds": time.process_time() - cpu,
                      "timers": {name: t.report() for name, t in timers.items()}}
            for t in timers.values():
                t.enabled = False
            print(RESULT_MARKER + json.dumps(result), flush=True)
            while True:  # keep answering until stopped, so the other side finishes its window
                executor.spin_once(timeout_sec=0.1)
    except KeyboardInterrupt:
        return 0


@retried
def profile_loop(log_dir: Path, warmup: float, duration: float) -> dict:
    """Where a step's wall time goes: both nodes' callbacks timed in their own processes."""
    import signal

    with private_domain() as domain_id:
        processes = loop_processes(domain_id, log_dir, profile=(warmup, duration))
        try:
            start_loop(processes)
            results = {role: result_line(p, timeout=RESULT_TIMEOUT + warmup + duration)
                       for role, p in zip(("controller", "plant"), processes, strict=True)}
        finally:
            for process in reversed(processes):
                if process.running:
                    os.kill(process.pid, signal.SIGINT)
                process.close()
    plant, controller = results["plant"], results["controller"]
    steps = plant["timers"]["callback"]["calls"]
    period_us = plant["seconds"] / steps * 1e6
    parts = {f"plant {k}": v["us_per_call"] * v["calls"] / steps
             for k, v in plant["timers"].items() if v["calls"]}
    parts.update({f"controller {k}": v["us_per_call"] * v["calls"] / steps
                  for k, v in controller["timers"].items() if v["calls"]})
    in_callbacks = parts["plant callback"] + parts["controller callback"]
    return {"steps_per_second": steps / plant["seconds"], "period_us": period_us,
            "us_per_step": parts, "outside_callbacks_us": period_us - in_callbacks,
            "cpu_share": {"plant": plant["cpu_seconds"] / plant["seconds"],
                          "controller": controller["cpu_seconds"] / controller["seconds"]},
            "raw": results}


# -- the benchmark ---------------------------------------------------------------------

def run(quick: bool = False, log_dir: str | os.PathLike | None = None) -> dict:
    """Interleaved loop and ping-pong measurements, the ratios, and a profile.

    Parameters
    ----------
    quick : bool
        Two rounds of 1.5 s windows (~50 s); the full run is five rounds
        of 5 s windows (~2.5 min).
    log_dir : path, optional
        Where the processes' logs go (a temporary directory by default).
    """
    rounds, warmup, duration = (2, 0.5, 1.5) if quick else (5, 1.0, 5.0)
    variants = {"loop": lambda d: measure_loop(d, warmup, duration),
                "pingpong": lambda d: measure_pingpong(d, warmup, duration),
                SERIALIZED_PINGPONG: lambda d: measure_pingpong(d, warmup, duration,
                                                                "serialized")}
    with contextlib.ExitStack() as stack:
        if log_dir is None:
            log_dir = stack.enter_context(tempfile.TemporaryDirectory(prefix="bench-ros-loop-"))
        log_dir = Path(log_dir)
        log_dir.mkdir(parents=True, exist_ok=True)
        measurements = {v: [] for v in variants}
        for _ in range(rounds):
            for variant, measure in variants.items():
                measurements[variant].append(measure(log_dir))
        profile = profile_loop(log_dir, warmup, duration)
    rates = {v: summarize(r["steps_per_second"] for r in rs) for v, rs in measurements.items()}
    ratios = {baseline: summarize(a["steps_per_second"] / b["steps_per_second"]
                                  for a, b in zip(measurements["loop"], measurements[baseline],
                                                  strict=True))
              for baseline in variants if baseline != "loop"}
    loop_tau = summarize(r["tau_per_second"] for r in measurements["loop"])
    return {"quick": quick, "rounds": rounds, "warmup_s": warmup, "window_s": duration,
            "executor": node_executor(), "gain_a": LOOP_GAIN, "sensor_noise": LOOP_NOISE,
            "rates": rates, "ratios": ratios, "loop_tau_per_second": loop_tau,
            "profile": profile, "measurements": measurements,
            "goal_met": ratios["pingpong"]["median"] >= RATIO_GOAL}


def limit_summary(report: dict) -> str:
    """One sentence on where the loop's time goes, from the profile and the ping-pongs."""
    profile, parts = report["profile"], report["profile"]["us_per_step"]
    pingpong_us = {v: 1e6 / report["rates"][v]["median"]
                   for v in ("pingpong", SERIALIZED_PINGPONG)}
    return (f"per step ({profile['period_us']:.0f} us while profiled): plant callback "
            f"{parts['plant callback']:.0f} us (integrator {parts['plant integrator']:.0f} us, "
            f"publishing {parts['plant publish (all streams)']:.0f} us of which the sample "
            f"{parts['plant publish sample']:.0f} us), controller callback "
            f"{parts['controller callback']:.0f} us (law {parts['controller control law']:.0f}"
            f" us, publish {parts['controller publish command']:.0f} us); outside the callbacks "
            f"(executor + DDS) {profile['outside_callbacks_us']:.0f} us. A bare round trip "
            f"takes {pingpong_us['pingpong']:.0f} us with rclpy messages and "
            f"{pingpong_us[SERIALIZED_PINGPONG]:.0f} us serialized like the nodes")


def table_rows(report: dict) -> list[Row]:
    """Rows of the bench table."""
    rates, ratios = report["rates"], report["ratios"]
    names = {"single": "SingleThreadedExecutor", "events": "EventsExecutor"}
    executor = names[report["executor"]]
    baselines = {"pingpong": f"bare rclpy ping-pong ({executor}, message objects)",
                 SERIALIZED_PINGPONG: "same ping-pong serialized like the nodes "
                                      "(like for like)"}
    rows = []
    for baseline, label in baselines.items():
        goal = baseline == "pingpong"
        rows.append(Row("ROS loop", "plant + controller lockstep, steps/s",
                        format_spread(rates["loop"], ".0f"),
                        f"{label} {format_spread(rates[baseline], '.0f')} round trips/s",
                        ratios[baseline]["median"], f">= {RATIO_GOAL:g}x" if goal else "",
                        ratios[baseline]["median"] >= RATIO_GOAL if goal else None))
    rows.append(Row("ROS loop", "simulated tau per wall s (h = 0.0005)",
                    format_spread(report["loop_tau_per_second"], ".3f")))
    return rows


def format_table(report: dict) -> str:
    lines = [f"ROS loop ({report['rounds']} interleaved rounds of {report['window_s']:g} s; "
             f"controller a = {report['gain_a']:g}, sensor noise {report['sensor_noise']:g})"]
    for variant, rate in report["rates"].items():
        ratio = report["ratios"].get(variant)
        lines.append(f"  {variant:<24} {format_spread(rate, '.0f')} steps/s"
                     + (f"   loop / this {format_spread(ratio, '.2f')}" if ratio else ""))
    lines.append("  " + limit_summary(report))
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bifmorph_nodes.tools.bench.ros_loop",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("mode", nargs="?", default="bench",
                        choices=("bench", "profile-plant", "profile-controller"))
    parser.add_argument("--quick", action="store_true", help="two short rounds (~30 s)")
    parser.add_argument("--json", action="store_true", help="print the report as JSON")
    parser.add_argument("--warmup", type=float, default=1.0, help="profile: seconds not timed")
    parser.add_argument("--duration", type=float, default=5.0, help="profile: seconds timed")
    argv = list(sys.argv[1:] if argv is None else argv)
    split = argv.index("--ros-args") if "--ros-args" in argv else len(argv)
    args = parser.parse_args(argv[:split])
    ros_args = argv[split:]
    if args.mode != "bench":
        return _profile_node(args.mode.removeprefix("profile-"), args.warmup, args.duration,
                             ros_args)
    report = run(quick=args.quick)
    print(json.dumps(report, indent=2) if args.json else format_table(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
