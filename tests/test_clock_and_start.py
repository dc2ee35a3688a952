"""A clean start on one clock (issue 16, items 1, 2, 3 and 5).

Nodes are started as ``ros2 run`` would start them (:class:`NodeProcess`,
the installed ``config/bifmorph.yaml``):

* a plant started alone waits, with an INFO line and no fault, until a
  controller has matched, then the loop runs;
* a recorded run holds every sample and every command from step 0 on (the
  plant waits for the recorder), in non-decreasing log time, and every header
  of every topic is stamped on the plant's simulated clock;
* nodes that stop leave nothing behind for a recorder that lags: each waits
  until its readers have what it published.
"""
from __future__ import annotations

import os
import re
import signal
import sys
import time
from pathlib import Path

from bifmorph_msgs.msg import SensorSample
from bifmorph_nodes.ros import topics
from bifmorph_nodes.tools.launcher import config_path

sys.path.insert(0, str(Path(__file__).resolve().parent / "bag"))
from bag_checks import (  # noqa: E402 - test helpers next to the bag tests
    COMMAND,
    SENSOR,
    loop_steps,
    mcap_files,
    order_problems,
    stamps_off_the_sim_clock,
)

#: The plant's control period in these runs: the default's double, as in bags/.
H = 0.001
#: Wall seconds the plant is left alone: three command timeouts (plant default 1 s).
ALONE = 3.0
#: Seconds the recorded run goes on after sample 0.
RUN = 3.0
#: Wall seconds a node gets to exit after SIGINT (generous: two loaded cores).
STOP_TIMEOUT = 15.0
#: How many samples a stamp may trail the plant's sim time when it was sent:
#: the scheduler stamps with the last /clock it has (one per clock_decimation =
#: 10 samples; 10-12 samples behind in a quiet run) and may work behind the
#: plant, at most as far as the loop's history holds.
STAMP_LAG = topics.LOOP_QOS.depth


def node_params(node: str, **params) -> dict:
    """Overrides that win over the node's own section of the params file."""
    return {f"{node}:{name}": value for name, value in params.items()}


def test_a_plant_alone_waits_for_its_controller_without_a_fault(node_process, probe):
    plant = node_process("plant", params_file=config_path("bifmorph.yaml"),
                         params=node_params("plant", control_period=H))
    plant.wait_for_graph("plant", publishers=[topics.SENSOR], subscribers=[topics.COMMAND],
                         timeout=60.0)
    plant.wait_for_log("plant ready", timeout=30.0)
    time.sleep(ALONE)
    log = plant.log()
    assert re.search(r"\[INFO\].*waiting for a controller", log), log
    assert "ERROR" not in log and "SAFE" not in log, log
    samples = probe.collect(SensorSample, topics.SENSOR, topics.LOOP_QOS)
    node_process("controller", params_file=config_path("bifmorph.yaml"))
    assert probe.spin_until(lambda: samples and samples[-1].step > 100, timeout=30.0), \
        plant.log()
    assert "ERROR" not in plant.log() and "SAFE" not in plant.log(), plant.log()


def test_a_recorded_run_holds_every_step_in_order_on_the_sim_clock(node_process, tmp_path):
    config = config_path("bifmorph.yaml")
    plant = node_process("plant", params_file=config, params=node_params(
        "plant", control_period=H, wait_for_recorders=["recorder"]))
    controller = node_process("controller", params_file=config)
    scheduler = node_process("scheduler", params_file=config,
                             params=node_params("scheduler", b_values=[0.0]))
    # the loop could run now, but the plant waits for the recorder
    plant.wait_for_log(r"\[INFO\].*waiting for recorder 'recorder' on sensor/sample", 60.0)
    scheduler.wait_for_log("scheduler ready", 60.0)
    recorder = node_process("recorder", params_file=config, params=node_params(
        "recorder", output_directory=str(tmp_path), bag_name="run", discovery_period=0.1,
        exclude=r"/rosout|/parameter_events|.*/plant/shape"))
    plant.wait_for_log("sample 0 goes out", timeout=60.0)
    time.sleep(RUN)
    for process in (plant, controller, scheduler):  # the loop stops, then its observers
        process.interrupt(timeout=STOP_TIMEOUT)
    time.sleep(0.5)  # the last answer reaches the recorder
    assert recorder.interrupt(timeout=STOP_TIMEOUT) == 0, recorder.log()
    # nothing lost on the loop's topics
    finished = re.search(r"finished: \d+ messages, .*", recorder.log())
    assert finished, recorder.log()
    lossy = re.findall(r"(/[\w/]+) \d+ \(\d+ dropped\)", finished.group(0))
    assert not {"/sensor/sample", "/actuator/command", "/clock"} & set(lossy), recorder.log()

    bag = tmp_path / "run"
    steps = loop_steps(bag)
    assert steps[SENSOR], recorder.log()
    last = max(steps[SENSOR])
    assert last > 100
    # every step from 0 once (a repeated sample is answered again: twice each); the plant
    # stops first, and its last sample may still be in flight to the controller then
    # (measured once: the bag held sample 3944 and no command for it)
    assert sorted(set(steps[SENSOR])) == list(range(last + 1))
    answered = sorted(set(steps[COMMAND]))
    assert answered in (list(range(last + 1)), list(range(last))), answered[-3:]
    unanswered = steps[SENSOR].count(last) if len(answered) == last else 0
    assert len(steps[SENSOR]) - unanswered == len(steps[COMMAND])
    for path in mcap_files(bag):
        assert order_problems(path) == []
    assert stamps_off_the_sim_clock(bag, STAMP_LAG) == []


def test_a_node_that_stops_first_lets_a_slow_recorder_take_its_last_messages(
        node_process, tmp_path):
    """What the loop published before its Ctrl-C reaches a recorder that lags behind.

    A reliable writer resends what a reader missed from its history, but only
    while it exists. A recorder held by SIGSTOP takes nothing, so the loop's
    last messages wait in the writers while the loop nodes stop; the recorder
    resumes a moment later, when (before the fix) they had gone with their
    processes: the bag then ended hundreds of steps early, and nothing said so.
    """
    config = config_path("bifmorph.yaml")
    plant = node_process("plant", params_file=config, params=node_params(
        "plant", control_period=H, wait_for_recorders=["recorder"]))
    loop = [plant, node_process("controller", params_file=config),
            node_process("scheduler", params_file=config,
                         params=node_params("scheduler", b_values=[0.0]))]
    recorder = node_process("recorder", params_file=config, params=node_params(
        "recorder", output_directory=str(tmp_path), bag_name="run", discovery_period=0.1,
        exclude=r"/rosout|/parameter_events|.*/plant/shape"))
    plant.wait_for_log("sample 0 goes out", timeout=60.0)
    time.sleep(1.0)
    os.kill(recorder.pid, signal.SIGSTOP)
    try:
        time.sleep(1.0)  # the loop goes on: over a thousand samples the recorder does not take
        for process in loop:
            os.kill(process.pid, signal.SIGINT)
        time.sleep(0.3)
    finally:
        os.kill(recorder.pid, signal.SIGCONT)
    for process in loop:
        assert process.interrupt(timeout=STOP_TIMEOUT) == 0, process.log()
    assert recorder.interrupt(timeout=STOP_TIMEOUT) == 0, recorder.log()
    stopped = re.search(r"plant stopping at .* \(step (\d+)\)", plant.log())
    assert stopped, plant.log()
    steps = loop_steps(tmp_path / "run")
    assert sorted(set(steps[SENSOR])) == list(range(int(stopped.group(1)) + 1)), \
        (max(steps[SENSOR], default=None), stopped.group(0),
         [p.log()[-1500:] for p in (*loop, recorder)])
