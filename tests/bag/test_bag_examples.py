"""The example bags in bags/ (recorded by scripts/record_example_bags.sh).

Skipped until the bags exist. For each bag: it is finished and indexed,
``bifmorph bag analyze`` re-detects the recorded boundary points from the
recorded samples and gains (exit 0), |w| at the sensor never reached the
plant's hard limit, replaying the boundary points into a fresh detector
gives the recorded damage estimate within the stated uncertainties, the bag
holds every sample and command from step 0 on, its log times never decrease
(chunks do not overlap), and every header is stamped on the plant's simulated
clock.
"""
from __future__ import annotations

import subprocess
import threading
import time
from pathlib import Path

import pytest
from bag_checks import (
    COMMAND,
    SENSOR,
    loop_steps,
    mcap_files,
    order_problems,
    stamps_off_the_sim_clock,
)

from bifmorph_nodes.bag.analysis import compare_estimates, estimate_summary
from bifmorph_nodes.bag.reader import open_bag
from bifmorph_nodes.ros.topics import LOOP_QOS

BAGS = Path(__file__).resolve().parents[2] / "bags"
EXAMPLES = ("healthy_sweep", "mid10_sweep")
#: plant.hard_displacement_limit in config/bifmorph.yaml (W/h).
HARD_LIMIT = 1.0
#: How many samples a header stamp may trail the plant's sim time when it was
#: sent: nodes stamp with the last /clock they have (one per 10 samples) and may
#: work behind the plant, at most as far as the loop's history holds (further
#: behind, they would lose samples). Measured in the bags, recorded on two
#: loaded cores: the scheduler's status up to 2300 samples behind, the
#: detector's estimate 1500 (stamped when its points came in). Wall-clock
#: stamps (~1.8e9 s) fail by far.
STAMP_LAG = LOOP_QOS.depth


def example(name: str) -> Path:
    path = BAGS / name
    if not (path / "metadata.yaml").is_file():
        pytest.skip(f"{path} not recorded yet (scripts/record_example_bags.sh)")
    return path


def of_type(bag_dir: Path, type_name: str) -> list:
    """Decoded messages of one type, in receive order."""
    return [m for m in open_bag(bag_dir).messages(decode=True) if m.type == type_name]


@pytest.mark.parametrize("name", EXAMPLES)
def test_example_bag_is_finished_and_reanalysis_agrees(name):
    path = example(name)
    summary = open_bag(path).summary()
    assert not summary.recovered and summary.message_count > 0
    counts = {t.type: t.message_count for t in summary.topics}
    assert counts.get("bifmorph_msgs/msg/BoundaryPoint", 0) > 0
    done = subprocess.run(["bifmorph", "bag", "analyze", str(path)], capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr


@pytest.mark.parametrize("name", EXAMPLES)
def test_displacement_never_reached_the_hard_limit(name):
    path = example(name)
    samples = of_type(path, "bifmorph_msgs/msg/SensorSample")
    assert samples
    assert max(abs(m.decoded.displacement) for m in samples) < HARD_LIMIT


@pytest.mark.parametrize("name", EXAMPLES)
def test_replayed_points_give_a_fresh_detector_the_recorded_estimate(
        name, node_process, ros_context):
    import rclpy

    from bifmorph_msgs.msg import DamageEstimate
    from bifmorph_nodes.ros import topics
    from bifmorph_nodes.tools.launcher import config_path

    path = example(name)
    recorded = of_type(path, "bifmorph_msgs/msg/DamageEstimate")
    points = of_type(path, "bifmorph_msgs/msg/BoundaryPoint")
    if not recorded:
        pytest.skip(f"{name} holds no DamageEstimate")
    want = recorded[-1].decoded
    node = rclpy.create_node("estimate_listener")
    estimates = []
    node.create_subscription(DamageEstimate, topics.ESTIMATE, estimates.append,
                             topics.LATCHED_QOS)
    executor = rclpy.executors.SingleThreadedExecutor()
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    try:
        node_process("detector", params_file=config_path("bifmorph.yaml"))
        node_process("replay", params={"bag": str(path), "include": ".*/boundary/points",
                                       "rate": 1000.0, "wait_for_subscribers": 1,
                                       "delay": 0.2})
        deadline = time.monotonic() + 300.0
        while time.monotonic() < deadline and not any(
                e.points_used == len(points) for e in estimates):
            time.sleep(0.2)
    finally:
        executor.shutdown()
        spinner.join(timeout=5.0)
        node.destroy_node()
    got = next(e for e in estimates if e.points_used == len(points))
    # within the stated uncertainties, by the agreement rule of `bag analyze`: the same
    # points need not give the same best location on another machine (AMD: 0.5, the
    # recorded 0.575), nor after the identifier changes
    agreement = compare_estimates(estimate_summary(want), estimate_summary(got),
                                  names=("recorded", "replayed"))
    assert agreement.agree, agreement.differences


@pytest.mark.parametrize("name", EXAMPLES)
def test_example_bag_holds_every_sample_and_command_from_step_0(name):
    steps = loop_steps(example(name))
    last = max(steps[SENSOR])
    assert steps[SENSOR][0] == 0 and steps[COMMAND][0] == 0
    assert sorted(set(steps[SENSOR])) == list(range(last + 1))
    assert set(steps[COMMAND]) == set(steps[SENSOR])
    assert len(steps[SENSOR]) == len(steps[COMMAND])


@pytest.mark.parametrize("name", EXAMPLES)
def test_example_bag_passes_the_strict_message_order_check(name):
    for path in mcap_files(example(name)):
        assert order_problems(path)[:3] == []


@pytest.mark.parametrize("name", EXAMPLES)
def test_example_bag_headers_are_on_the_sim_clock(name):
    assert stamps_off_the_sim_clock(example(name), STAMP_LAG)[:3] == []
