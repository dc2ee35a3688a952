"""A clean start on one clock (issue 16, items 1, 2, 3 and 5).

Nodes are started as ``ros2 run`` would start them (:class:`NodeProcess`,
the installed ``config/bifmorph.yaml``):

* a plant started alone waits, with an INFO line and no fault, until a
  controller has matched, then the loop runs;
* a recorded run holds every sample and every command from step 0 on (the
  plant waits for the recorder), in non-decreasing log time, and every header
  of every topic is stamped on the plant's simulated clock.
"""
from __future__ import annotations

import re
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
    # nothing lost on the loop's topics; the latched depth-1 topics (statuses, the lease)
    # keep only their newest message by design, so a loaded recorder may skip some there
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
