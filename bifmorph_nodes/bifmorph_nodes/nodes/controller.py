"""controller: closes f = a w + b w' + beta w^3 - gamma w^5 at the actuator.

Subscribes to ``sensor/sample``, answers every new sample with one
``actuator/command`` stamped with the step it answers, and takes its gains
from ``controller/gains`` (latched, so a restarted controller resumes with
the current gains). Parameters give the initial gains and the safety limits.
In lockstep it answers only the samples the scheduler's ``controller/lease``
allows (:class:`.core.controller.FeedbackController`); a sample past the
bound waits for the bound to move, and the plant's watchdog covers a
scheduler that is late (repeat, then SAFE). A scheduler that is gone (its
lease writer left the graph) ends the lease: the controller answers every
sample again with the last gains.
Samples come in and commands go out as serialized bytes (:mod:`.wire`); a
sample whose bytes are not a ``SensorSample`` is counted and not answered.
Stations: the loop closes at the gains' ``station_position`` (unset: at each
sample's station); a sample from another station is answered with zero force
at the gains' station (``LAW_MOVING``), which moves the plant there
(:mod:`.core.controller`).
"""
from __future__ import annotations

import math
import struct

from rclpy.node import Node

from bifmorph_msgs.msg import ActuatorCommand, FeedbackGains, LoopLease, SensorSample

from ..core.loop.controller import FeedbackController
from ..core.loop.feedback import FeedbackLaw
from ..core.validation import ParameterError, require_range
from ..ros import topics
from ..ros.conversions import command_to_wire, law_from_gains
from ..ros.node_main import exit_after
from ..ros.parameters import ParameterSpec, ParameterTable
from ..ros.wire import SAMPLE

#: Hard |w| at the sensor above which the controller commands zero force
#: (W/h; NOTES.md: the designed subcritical limit cycle is ~0.1).
DEFAULT_DISPLACEMENT_LIMIT = 0.5
#: Wall seconds between looks for the lease's writer on the graph (a dead
#: scheduler must not hold the loop; the plant's SAFE comes after 1 s).
LEASE_CHECK_PERIOD = 0.5

PARAMETERS = (
    ParameterSpec("a", 0.0, "linear gain on w(x_s) (nondimensional force per unit w)"),
    ParameterSpec("b", 0.0, "linear gain on w'(x_s) (nondimensional force per unit w')"),
    ParameterSpec("beta", 0.0, "cubic gain: + beta w^3 (nondimensional)"),
    ParameterSpec("gamma", 0.0, "quintic gain: - gamma w^5 (nondimensional)"),
    ParameterSpec("force_limit", math.inf, "actuator saturation |f| <= force_limit "
                  "(nondimensional force; .inf for none)", low=0.0),
    ParameterSpec("enabled", True, "feedback closed at start (false: zero force until gains "
                  "arrive)"),
    ParameterSpec("displacement_limit", DEFAULT_DISPLACEMENT_LIMIT,
                  "hard |w(x_s)| limit: above it the force is zero (W/h)", low=0.0),
    ParameterSpec("cubic_output", 0, "output the nonlinear terms act on: 0 = w, 1 = w'",
                  low=0, high=1),
    ParameterSpec("wait_for_lease", False, "lockstep: answer nothing until the scheduler's "
                  "first lease (a deterministic start: the scheduler sees sample 0 first)",
                  read_only=True),
)


def _config(values: dict) -> tuple[FeedbackLaw, bool, float]:
    law = FeedbackLaw(a=values["a"], b=values["b"], beta=values["beta"], gamma=values["gamma"],
                      force_limit=values["force_limit"], cubic_output=values["cubic_output"])
    limit = require_range("displacement_limit", values["displacement_limit"], 0.0, math.inf,
                          low_open=True, finite=False)
    return law, values["enabled"], limit


class ControllerNode(Node):
    """Thin adapter over :class:`core.controller.FeedbackController`."""

    def __init__(self):
        super().__init__("controller")
        self._parameter_table = ParameterTable(self, PARAMETERS, _config, self._apply_parameters)
        law, enabled, limit = self._parameter_table.config
        self._controller = FeedbackController(law, enabled=enabled, displacement_limit=limit)
        self._publisher = self.create_publisher(ActuatorCommand, topics.COMMAND, topics.LOOP_QOS)
        # the loop's two topics go serialized: rclpy's message conversion costs more than
        # the answer (wire.py)
        self.create_subscription(SensorSample, topics.SENSOR, self._on_sample, topics.LOOP_QOS,
                                 raw=True)
        self.create_subscription(FeedbackGains, topics.GAINS, self._on_gains, topics.LATCHED_QOS)
        self.create_subscription(LoopLease, topics.LEASE, self._on_lease, topics.LATCHED_QOS)
        if self._parameter_table.values["wait_for_lease"]:
            self._controller.grant(0, 0)
        self._waiting = None  # (header, sample) past the lease, answered when it moves
        self._lease_seen = False  # a lease writer was on the graph
        self.create_timer(LEASE_CHECK_PERIOD, self._check_lease_writer)
        self._warned_rejected = False
        self._malformed_samples = 0
        self.get_logger().info(
            f"controller ready: a={law.a:g} b={law.b:g} beta={law.beta:g} gamma={law.gamma:g} "
            f"force_limit={law.force_limit:g} |w| limit={limit:g}")

    def _apply_parameters(self, config) -> None:
        law, enabled, limit = config
        controller = self._controller
        controller.displacement_limit = limit
        controller.set_gains(law, enabled=enabled, sequence=controller.gains_sequence)

    def _on_gains(self, msg: FeedbackGains) -> None:
        try:
            law = law_from_gains(msg, cubic_output=self._controller.law.cubic_output)
            self._controller.set_gains(law, enabled=msg.enabled, sequence=msg.sequence,
                                       kick_force=msg.kick_force, kick_samples=msg.kick_samples,
                                       from_step=msg.apply_from_step,
                                       station=msg.station_position)
        except ParameterError as error:
            self.get_logger().error(f"gains #{msg.sequence} rejected, keeping the previous "
                                    f"gains: {error}")
        self._answer_waiting()

    def _on_lease(self, msg: LoopLease) -> None:
        self._lease_seen = True
        if msg.answer_before == LoopLease.UNLIMITED:
            self._controller.end_lease()
        else:
            self._controller.grant(msg.answer_before, msg.gains_sequence)
        self._answer_waiting()

    def _check_lease_writer(self) -> None:
        if self._lease_seen and self._controller.leased and \
                self.count_publishers(topics.LEASE) == 0:
            self._lease_seen = False
            self._controller.end_lease()
            self.get_logger().warning("the scheduler's lease writer left the graph: answering "
                                      "every sample with the last gains")
            self._answer_waiting()

    def _answer_waiting(self) -> None:
        if self._waiting is not None and self._controller.may_answer(self._waiting[1].step):
            header, sample = self._waiting
            self._waiting = None
            self._answer(header, sample)

    def _on_sample(self, data: bytes) -> None:
        try:
            header, sample = SAMPLE.decode(data)
        except struct.error:  # not a SensorSample's bytes: nothing to answer
            self._malformed_samples += 1
            return
        if not self._controller.may_answer(sample.step):
            self._waiting = (header, sample)  # past the lease: answered when it moves
            return
        self._answer(header, sample)

    def _answer(self, header: bytes, sample) -> None:
        command = self._controller.answer(sample.step, sample.displacement, sample.slope,
                                          station=sample.station_position)
        if command is None:
            return
        if self._controller.rejected_samples and not self._warned_rejected:
            self._warned_rejected = True
            self.get_logger().warning(
                f"non-finite sample at step {sample.step} (w={sample.displacement}, "
                f"w'={sample.slope}): commanding zero force; further ones are only counted")
        # the answer carries the sample's header: its stamp and frame
        self._publisher.publish(command_to_wire(command, header))

    def destroy_node(self):
        c = self._controller
        self.get_logger().info(f"controller stopping: {self._malformed_samples} malformed and "
                               f"{c.rejected_samples} non-finite samples, "
                               f"{c.stale_samples} stale samples, {c.limit_cuts} limit cuts, "
                               f"{c.late_gains} gains that arrived after their step")
        return super().destroy_node()


def main(args=None):
    """Console script ``controller``."""
    exit_after(ControllerNode, args)


if __name__ == "__main__":
    main()
