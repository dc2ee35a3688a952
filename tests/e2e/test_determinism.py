"""A lockstep interrogation is a pure function of its inputs, however slowly the scheduler runs.

The loop's three nodes (plant, controller, scheduler) run as processes twice
on the same panel and b: once as installed, once with a scheduler that
sleeps on every sample it is shown (a subclass run with ``python -c``, so no
production switch exists for it). The lease (``controller/lease``) keeps the
controller from answering a sample the scheduler could still decide about,
so both runs go through the same samples, switch gains at the same steps
and publish the same boundary points, bit for bit (same machine, same
binaries). Without the lease the slowed scheduler's gains land later and
the points differ.
"""
from __future__ import annotations

import sys

import pytest

from bifmorph_msgs.msg import BoundaryPoint, SchedulerStatus
from bifmorph_nodes.ros import topics
from bifmorph_nodes.tools.launcher import config_path

PERIOD = 0.001
B_VALUES = [0.0]
#: Wall seconds the slowed scheduler sleeps per sample: twice the time a sample of
#: the loop takes when the scheduler keeps up (~4000 steps/s), so it lags all the time.
SCHEDULER_DELAY = 0.0005
SLOW_SCHEDULER = f"""
import time
from bifmorph_nodes.nodes.scheduler import SchedulerNode
from bifmorph_nodes.ros.node_main import run_node


class SlowScheduler(SchedulerNode):
    def _on_sample(self, msg):
        time.sleep({SCHEDULER_DELAY})
        super()._on_sample(msg)


raise SystemExit(run_node(SlowScheduler))
"""
#: The plant's SAFE state after its command timeout is the answer to a loop that
#: stalls in wall time, by design not deterministic: on a machine this loaded
#: (load 20 on 2 cores) the normal run stalled over 1 s now and then.
COMMAND_TIMEOUT = 30.0
POINT_FIELDS = ("b", "a", "a_lower", "a_upper", "frequency", "amplitude", "subcritical",
                "confirmed")

pytestmark = [pytest.mark.timeout(300), pytest.mark.slow]


def interrogate(node_process, probe, points: list, statuses: list, slow: bool):
    """One run of the loop: its boundary points (tuples of ``POINT_FIELDS``), scheduler log."""
    first_point, first_status = len(points), len(statuses)
    defaults = config_path("bifmorph.yaml")
    # node-qualified: a bare -p loses against the node's own section of the file
    sweep = {"scheduler:b_values": B_VALUES}
    scheduler = node_process(sys.executable, arguments=["-c", SLOW_SCHEDULER],
                             params_file=defaults, params=sweep) if slow \
        else node_process("scheduler", params_file=defaults, params=sweep)
    # a controller that waits for the first lease starts the same way whenever the
    # scheduler came up
    controller = node_process("controller", params_file=defaults,
                              params={"controller:wait_for_lease": True})
    plant = node_process("plant", params_file=defaults, params={
        "plant:control_period": PERIOD, "plant:command_timeout": COMMAND_TIMEOUT})
    assert probe.spin_until(lambda: len(points) - first_point == len(B_VALUES) or any(
        s.phase == SchedulerStatus.PHASE_ABORTED for s in statuses[first_status:]),
        timeout=240.0), scheduler.log()[-3000:]
    assert "plant fault" not in scheduler.log()
    for process in (plant, controller, scheduler):
        assert process.interrupt(timeout=15.0) == 0
    return ([tuple(getattr(p, name) for name in POINT_FIELDS) for p in points[first_point:]],
            scheduler.log())


def test_a_slowed_scheduler_gives_the_same_boundary_points_bit_for_bit(node_process, probe):
    points = probe.collect(BoundaryPoint, topics.BOUNDARY, topics.BOUNDARY_QOS)
    statuses = probe.collect(SchedulerStatus, topics.SCHEDULER_STATUS, topics.LATCHED_QOS)
    normal, _ = interrogate(node_process, probe, points, statuses, slow=False)
    slowed, log = interrogate(node_process, probe, points, statuses, slow=True)
    assert len(normal) == len(B_VALUES), normal
    assert slowed == normal, log[-3000:]
