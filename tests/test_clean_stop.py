"""Ctrl-C twice, as a user does under ``ros2 run``: a quiet exit 0 and a finished bag.

A running plant-controller loop keeps a callback running almost all the
time, and a node left waiting (the plant, once the controller has stopped)
runs its watchdog timer, so a signal can land inside a callback. Before the
fix, rclpy's EventsExecutor logged such an interrupt as "[FATAL] [plant]:
Exception in 'timers' callback: KeyboardInterrupt" with a traceback, and a
second Ctrl-C during Python's finalization killed the process (exit -2). A
node that interrupts itself inside its own timer callback makes the first
case certain.
"""
from __future__ import annotations

import os
import signal
import stat
import sys
import time

import pytest

from bifmorph_msgs.msg import PlantStatus
from bifmorph_nodes.bag.reader import open_bag
from bifmorph_nodes.ros import topics

#: Seconds between the two SIGINTs: a quick double Ctrl-C.
DOUBLE_PRESS = 0.05
#: Seconds between one node's Ctrl-C and the next's (several watchdog periods of the plant).
BETWEEN_NODES = 0.3
#: Words a clean stop never logs.
NOISE = ("Traceback", "FATAL", "Exception")
#: Steps the loop runs before the interrupt (about 0.3 s at h = 0.001 in real time).
RUNNING_STEPS = 300
#: Seconds a node gets to exit (the recorder finishes its file; a loaded 2-core machine).
EXIT_TIMEOUT = 20.0


def _double_ctrl_c(process) -> None:
    os.kill(process.pid, signal.SIGINT)
    time.sleep(DOUBLE_PRESS)
    if process.running:
        os.kill(process.pid, signal.SIGINT)


def _wait_exit(process) -> int | None:
    deadline = time.monotonic() + EXIT_TIMEOUT
    while process.running and time.monotonic() < deadline:
        time.sleep(0.05)
    return process.returncode


@pytest.mark.timeout(120)
def test_ctrl_c_twice_stops_every_node_quietly_and_the_bag_is_finished(
        node_process, probe, tmp_path):
    statuses = probe.collect(PlantStatus, topics.PLANT_STATUS, topics.LATCHED_QOS)
    bag_path = tmp_path / "bag"
    recorder = node_process("recorder", params={"bag_name": str(bag_path),
                                                "include": f"/{topics.PLANT_STATUS}|"
                                                           f"/{topics.COMMAND}"})
    controller = node_process("controller")
    plant = node_process("plant", params={"control_period": 0.001, "status_period": 0.01})
    for process, name in ((controller, "controller"), (plant, "plant")):
        process.wait_for_graph(name)
    # the recorder finds topics by polling the graph: under load it may subscribe
    # after the loop has started, so the loop's steps count from that subscription
    recorder.wait_for_graph("recorder", subscribers=[topics.PLANT_STATUS, topics.COMMAND],
                            timeout=60.0)
    assert probe.spin_until(lambda: statuses, timeout=60.0), "the plant published no status"
    recorded_from = statuses[-1].step
    assert probe.spin_until(lambda: statuses[-1].step >= recorded_from + RUNNING_STEPS,
                            timeout=60.0), "the loop did not run"

    # the controller first: the plant then waits for commands in its watchdog timer,
    # where the "[FATAL] ... 'timers' callback: KeyboardInterrupt" came from
    nodes = {"controller": controller, "plant": plant, "recorder": recorder}
    for process in nodes.values():
        _double_ctrl_c(process)
        time.sleep(BETWEEN_NODES)
    for name, process in nodes.items():
        code = _wait_exit(process)
        log = process.log()
        assert code == 0, f"{name} exited {code}:\n{log}"
        noise = [line for line in log.splitlines() if any(word in line for word in NOISE)]
        assert not noise, f"{name}:\n{log}"
    summary = open_bag(bag_path).summary()
    assert not summary.recovered, "the recorder did not finish its file"
    counts = {topic.name: topic.message_count for topic in summary.topics}
    assert counts.get(f"/{topics.PLANT_STATUS}", 0) > 0 and \
        counts.get(f"/{topics.COMMAND}", 0) > 0, counts


#: A node that presses Ctrl-C twice inside its own timer callback, run as a console
#: script is (exit_after); it says when atexit runs and when the interpreter tears down
#: its modules (the 2-4 s under load that exit_after skips).
SELF_INTERRUPTING = f"""#!{sys.executable}
import atexit
import os
import signal

from rclpy.node import Node

from bifmorph_nodes.ros.node_main import exit_after


class Teardown:
    def __del__(self):
        print("interpreter teardown", flush=True)


TEARDOWN = Teardown()
atexit.register(print, "atexit handlers ran", flush=True)


class SelfInterrupting(Node):
    def __init__(self):
        super().__init__("self_interrupting")
        self.create_timer(0.05, self._on_timer)

    def _on_timer(self):
        for _ in range(2):
            os.kill(os.getpid(), signal.SIGINT)  # its handler runs inside this callback
        print("callback finished", flush=True)


exit_after(SelfInterrupting)
"""


@pytest.mark.timeout(60)
@pytest.mark.parametrize("executor", ["events", "single"])
def test_ctrl_c_inside_a_callback_is_no_exception(node_process, tmp_path, executor):
    script = tmp_path / "self_interrupting"
    script.write_text(SELF_INTERRUPTING)
    script.chmod(script.stat().st_mode | stat.S_IXUSR)
    process = node_process(script, env={"BIFMORPH_EXECUTOR": executor})
    assert _wait_exit(process) == 0, process.log()
    log = process.log()
    assert "callback finished" in log
    assert not any(word in log for word in NOISE), log
    # exit code 0 after the atexit handlers, without the interpreter's teardown
    assert "atexit handlers ran" in log and "interpreter teardown" not in log, log
