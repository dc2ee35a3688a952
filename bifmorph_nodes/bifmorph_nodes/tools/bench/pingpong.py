"""Bare rclpy ping-pong of the loop's messages: the transport baseline of the ROS loop bench.

Two processes, like plant and controller, with the same message types,
field contents, topics and QoS (:data:`topics.LOOP_QOS`) and the executor
the nodes spin (``spin_once`` in a loop, as :func:`node_main.run_node`), but
no model, no control law and no side streams::

    python -m bifmorph_nodes.tools.bench.pingpong echo --executor events
    python -m bifmorph_nodes.tools.bench.pingpong ping --executor events --warmup 1 --duration 5

``--wire messages`` (default): rclpy's message objects, what a bare rclpy
program does. ``--wire serialized``: the messages' bytes, published and
taken as the plant and the controller do (:mod:`..wire`), the like-for-like
baseline of the nodes. Both sides must use the same ``--executor``; the
wire formats interoperate.

``ping`` publishes a ``SensorSample`` with step k and publishes step k+1 as
soon as the ``ActuatorCommand`` answering k arrives; ``echo`` answers each
sample. ``ping`` prints one JSON line ``{"round_trips", "seconds",
"round_trips_per_second"}`` counted over ``duration`` after ``warmup`` and exits.
"""
from __future__ import annotations

import argparse
import json
import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from bifmorph_msgs.msg import ActuatorCommand, SensorSample

from ...ros import topics
from ...ros.node_main import SIGNAL_POLL
from ...ros.wire import COMMAND, SAMPLE

#: Seconds the ping waits for the echo to be matched before it gives up.
MATCH_TIMEOUT = 20.0
#: How the messages go: rclpy message objects, or their serialized bytes.
WIRES = ("messages", "serialized")
#: The ping's sample fields, and the echo's gain (the benchmark loop's).
SAMPLE_FIELDS = {"sensor_location": 0.5, "control_period": 0.0005, "displacement": 1e-3,
                 "slope": 1e-3, "station_position": 0.5}
ECHO_GAIN = -400.0


class Echo(Node):
    """Answers every sample with a command carrying its step (the controller's contract)."""

    def __init__(self, wire: str = "messages"):
        super().__init__("pingpong_echo")
        self._command = ActuatorCommand()
        self._publisher = self.create_publisher(ActuatorCommand, topics.COMMAND, topics.LOOP_QOS)
        serialized = wire == "serialized"
        self.create_subscription(SensorSample, topics.SENSOR,
                                 self._on_bytes if serialized else self._on_sample,
                                 topics.LOOP_QOS, raw=serialized)

    def _on_sample(self, msg: SensorSample) -> None:
        out = self._command
        out.header.stamp = msg.header.stamp
        out.step = msg.step
        out.force = out.requested_force = ECHO_GAIN * msg.displacement
        out.a = ECHO_GAIN
        self._publisher.publish(out)

    def _on_bytes(self, data: bytes) -> None:
        header, sample = SAMPLE.decode(data)
        force = ECHO_GAIN * sample.displacement
        self._publisher.publish(COMMAND.encode(header, sample.step, force, force, False,
                                               ECHO_GAIN, 0.0, 0.0, 0.0, 0, 0,
                                               sample.station_position))


class Ping(Node):
    """Publishes sample k+1 when the answer to k arrives; counts round trips."""

    def __init__(self, wire: str = "messages"):
        super().__init__("pingpong_ping")
        self.round_trips = 0
        self._serialized = wire == "serialized"
        self._sample = SensorSample(**SAMPLE_FIELDS)
        self._publisher = self.create_publisher(SensorSample, topics.SENSOR, topics.LOOP_QOS)
        self.create_subscription(ActuatorCommand, topics.COMMAND,
                                 self._on_bytes if self._serialized else self._on_command,
                                 topics.LOOP_QOS, raw=self._serialized)

    def matched(self) -> bool:
        """True once the echo subscribes to samples and publishes commands."""
        return (self._publisher.get_subscription_count() > 0
                and self.count_publishers(topics.COMMAND) > 0)

    def send(self) -> None:
        msg = self._sample
        step, sim_time = self.round_trips, self.round_trips * msg.control_period
        if self._serialized:
            self._publisher.publish(SAMPLE.encode(
                SAMPLE.header(int(sim_time), 0), step, sim_time, msg.displacement, msg.slope,
                msg.sensor_location, msg.control_period, msg.station_position))
            return
        msg.step, msg.sim_time = step, sim_time
        msg.header.stamp.sec = int(sim_time)
        self._publisher.publish(msg)

    def _on_command(self, msg: ActuatorCommand) -> None:
        self._answered(msg.step)

    def _on_bytes(self, data: bytes) -> None:
        self._answered(COMMAND.decode(data)[1].step)

    def _answered(self, step: int) -> None:
        if step != self.round_trips:
            return
        self.round_trips += 1
        self.send()


def make_executor(kind: str):
    """``single``: rclpy's ``SingleThreadedExecutor``; ``events``: its C++
    ``EventsExecutor`` (``rclpy.experimental``, Jazzy), the nodes' default."""
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor()
    return SingleThreadedExecutor()


def run_echo(executor_kind: str, wire: str, ros_args: list[str]) -> int:
    """Answer samples on ``executor_kind`` over ``wire`` until SIGINT."""
    rclpy.init(args=["prog", *ros_args])
    node = Echo(wire)
    executor = make_executor(executor_kind)
    executor.add_node(node)
    try:
        while rclpy.ok():  # spin() of the EventsExecutor answered nothing here (Jazzy)
            executor.spin_once(timeout_sec=SIGNAL_POLL)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def run_ping(warmup: float, duration: float, executor_kind: str = "single",
             wire: str = "messages") -> dict:
    """Ping until ``warmup + duration`` seconds after the first sample; return the counts."""
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = Ping(wire)
    executor = make_executor(executor_kind)
    executor.add_node(node)
    try:
        deadline = time.monotonic() + MATCH_TIMEOUT
        while not node.matched():
            if time.monotonic() > deadline:
                raise TimeoutError(f"no echo matched within {MATCH_TIMEOUT:g} s")
            executor.spin_once(timeout_sec=0.05)
        started = time.monotonic()
        node.send()
        start_count = start_time = None
        while True:
            executor.spin_once(timeout_sec=SIGNAL_POLL)
            now = time.monotonic()
            if start_time is None and now - started >= warmup:
                start_count, start_time = node.round_trips, now
            elif start_time is not None and now - start_time >= duration:
                trips, seconds = node.round_trips - start_count, now - start_time
                return {"round_trips": trips, "seconds": seconds,
                        "round_trips_per_second": trips / seconds}
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bifmorph_nodes.tools.bench.pingpong",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("role", choices=("ping", "echo"))
    parser.add_argument("--warmup", type=float, default=1.0, help="seconds not counted")
    parser.add_argument("--duration", type=float, default=5.0, help="seconds counted")
    parser.add_argument("--executor", choices=("single", "events"), default="single",
                        help="single: SingleThreadedExecutor (default); events: rclpy's "
                        "EventsExecutor (the nodes' default)")
    parser.add_argument("--wire", choices=WIRES, default="messages",
                        help="messages: rclpy message objects (default); serialized: their "
                        "bytes, as the plant and the controller send them")
    argv = list(sys.argv[1:] if argv is None else argv)
    split = argv.index("--ros-args") if "--ros-args" in argv else len(argv)
    args = parser.parse_args(argv[:split])
    if args.role == "echo":
        return run_echo(args.executor, args.wire, argv[split:])
    print(json.dumps(run_ping(args.warmup, args.duration, args.executor, args.wire)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
