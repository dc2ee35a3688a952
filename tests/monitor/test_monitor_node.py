"""The monitor as its own process: a synthetic stream of every message type in,
malformed ones included, SIGINT, then a finished .rrd with every view.

Also the pure message -> record conversions, on hand-built messages.
"""

from __future__ import annotations

import math
import os
import signal
import time

import pytest
from conftest import rrd_rows, verify_rrd

from bifmorph_msgs.msg import (
    BoundaryPoint,
    DamageEstimate,
    DamageMap,
    DeflectionShape,
    FeedbackGains,
    FoundDamage,
    PlantStatus,
    SchedulerStatus,
    SensorSample,
    SensorTrace,
)
from bifmorph_nodes.nodes import monitor as monitor_node
from bifmorph_nodes.ros import topics
from bifmorph_nodes.views import entities

H = 0.0005
SAMPLES = 600
TRACE_BATCH = 100  # samples per SensorTrace, as the plant's trace_batch
#: What the monitor subscribes to (signals:=trace, the default).
MONITOR_TOPICS = (topics.TRACE, topics.GAINS, topics.SCHEDULER_STATUS, topics.PLANT_STATUS,
                  topics.SHAPE, topics.BOUNDARY, topics.ESTIMATE, topics.DAMAGE_MAP)


def stamp(msg, t: float):
    msg.header.stamp.sec = int(t)
    msg.header.stamp.nanosec = int(round((t - int(t)) * 1e9))
    return msg


def test_conversions_name_the_enumerations():
    status = monitor_node.scheduler_from_msg(SchedulerStatus(
        phase=SchedulerStatus.PHASE_BISECTING, a=-400.0, frequencies=[30.0, 33.0]))
    assert status.phase == "bisecting" and status.frequencies == (30.0, 33.0)
    assert monitor_node.scheduler_from_msg(SchedulerStatus(phase=42)).phase == "unknown(42)"
    plant = monitor_node.plant_from_msg(PlantStatus(state=PlantStatus.STATE_TRIPPED,
                                                    mode=PlantStatus.MODE_REAL_TIME,
                                                    fault="|w| > 1"))
    assert (plant.state, plant.mode, plant.fault) == ("tripped", "real_time", "|w| > 1")
    point = monitor_node.point_from_msg(BoundaryPoint(kind=BoundaryPoint.KIND_PITCHFORK, a=1.0))
    assert point.kind == "pitchfork"
    estimate = monitor_node.estimate_from_msg(DamageEstimate(
        method=DamageEstimate.METHOD_MODEL_LESS, locations=[0.5], identifiable=[True]))
    assert estimate.method == "model-less" and estimate.identifiable == (True,)
    assert monitor_node.stamp_seconds(stamp(SensorSample(), 12.25).header) == 12.25
    snapshot = monitor_node.damage_map_from_msg(one_damage_map())
    assert snapshot.stations == (0.25, 0.5, 0.75) and snapshot.scenario == "quarter"
    (found,) = snapshot.damages
    assert (found.location, found.level, found.location_std, found.level_std) == (
        0.25, 0.1, 0.04, 0.005)


def test_build_config_names_bad_parameters():
    values = {spec.name: spec.default for spec in monitor_node.PARAMETERS}
    assert monitor_node.build_config(values).boundary.control_period == H
    for name, value, message in (("sink", "file", "sink must be one of"),
                                 ("boundary_b_range", [1.0, 0.0], "boundary_b_range"),
                                 ("sensor_location", 1.5, r"x_s \(sensor_location\)"),
                                 ("b_display_scale", -1.0, "b_display_scale")):
        with pytest.raises(ValueError, match=message):
            monitor_node.build_config({**values, name: value})
    # 0, the default: the stretch follows the data; a number fixes it
    assert monitor_node.build_config(values).scales == entities.DisplayScales()
    fixed = monitor_node.build_config({**values, "deflection_display_scale": 4.0}).scales
    assert fixed.deflection == 4.0 and fixed.b is None


def one_damage_map() -> DamageMap:
    """A map of the m = 8 panel with 10 % found at x = 1/4."""
    x = [k / 8 for k in range(1, 8)]
    return DamageMap(locations=x, levels=[0.1 if v == 0.25 else 0.0 for v in x],
                     level_std=[0.005] * 7, identifiable=[True] * 7,
                     stations=[0.25, 0.5, 0.75], scenario="quarter", damage_detected=True,
                     damages=[FoundDamage(location=0.25, location_std=0.04, level=0.1,
                                          level_std=0.005, consistent_locations=[0.25])])


def publish_stream(pubs) -> None:
    """Samples at ~2 kHz in trace batches, everything else now and then, malformed ones too."""
    for k in range(SAMPLES):
        t = k * H
        if k % TRACE_BATCH == 0:
            steps = range(k, k + TRACE_BATCH)
            w = [math.nan if j == 100 else 0.05 * math.sin(31.7 * j * H) for j in steps]
            pubs[topics.TRACE].publish(stamp(SensorTrace(
                first_step=k, first_time=t, control_period=H, sensor_location=0.5,
                displacement=w, slope=[0.1] * TRACE_BATCH, force=[-400.0 * v for v in w]), t))
        if k % 100 == 0:
            pubs[topics.GAINS].publish(stamp(FeedbackGains(sequence=k // 100, a=-400.0 - k,
                                                           enabled=True), t))
            pubs[topics.SCHEDULER_STATUS].publish(stamp(SchedulerStatus(
                phase=SchedulerStatus.PHASE_APPROACHING + (k // 300), a=-400.0 - k,
                growth_rate=math.nan if k == 0 else -0.1, frequencies=[] if k == 0 else
                [29.0, 34.0], predicted_a=-468.0, a_lower=math.nan, a_upper=math.nan,
                message=f"step {k}"), t))
            pubs[topics.PLANT_STATUS].publish(stamp(PlantStatus(
                state=PlantStatus.STATE_RUNNING, step=k, sim_time=t, scenario="mid10"), t))
            x = [i / 8 for i in range(9)]
            shape = ([0.0] * 5 if k == 200 else  # mismatched lengths
                     [math.nan] * 9 if k == 300 else [0.01 * xi * (1 - xi) for xi in x])
            pubs[topics.SHAPE].publish(stamp(DeflectionShape(step=k, sim_time=t, x=x, w=shape,
                                                             velocity=[]), t))
        time.sleep(0.0004)
    for index, a in enumerate((-420.0, math.nan, -425.0)):
        pubs[topics.BOUNDARY].publish(stamp(BoundaryPoint(
            kind=BoundaryPoint.KIND_HOPF, a=a, b=float(index), a_lower=-421.0, a_upper=-419.0,
            frequency=31.0, amplitude=0.1, scenario="mid10", index=index), SAMPLES * H))
    pubs[topics.ESTIMATE].publish(stamp(DamageEstimate(  # mismatched lengths, no fit
        locations=[0.25, 0.5], levels=[0.0, 0.1, 0.2], level_std=[0.01], identifiable=[True],
        best_location=0.5, best_level=0.1, damage_detected=False, summary="mismatched"),
        SAMPLES * H))
    pubs[topics.DAMAGE_MAP].publish(stamp(one_damage_map(), SAMPLES * H))


class _Publisher:
    """A node publishing every topic of the node set with the publishers' QoS."""

    def __init__(self, rclpy):
        self.node = rclpy.create_node("monitor_test_source")
        specs = ((SensorTrace, topics.TRACE, topics.MONITOR_QOS),
                 (FeedbackGains, topics.GAINS, topics.LATCHED_QOS),
                 (SchedulerStatus, topics.SCHEDULER_STATUS, topics.LATCHED_QOS),
                 (PlantStatus, topics.PLANT_STATUS, topics.LATCHED_QOS),
                 (DeflectionShape, topics.SHAPE, topics.MONITOR_QOS),
                 (BoundaryPoint, topics.BOUNDARY, topics.BOUNDARY_QOS),
                 (DamageEstimate, topics.ESTIMATE, topics.LATCHED_QOS),
                 (DamageMap, topics.DAMAGE_MAP, topics.LATCHED_QOS))
        self.pubs = {topic: self.node.create_publisher(cls, topic, qos)
                     for cls, topic, qos in specs}

    def wait_for_subscribers(self, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if all(pub.get_subscription_count() >= 1 for pub in self.pubs.values()):
                return
            time.sleep(0.05)
        missing = [t for t, pub in self.pubs.items() if pub.get_subscription_count() < 1]
        pytest.fail(f"the monitor did not subscribe to {missing} within {timeout} s")

    def close(self):
        self.node.destroy_node()


@pytest.mark.timeout(60)
def test_monitor_process_writes_every_view_and_survives_malformed_input(
        node_process, ros_context, tmp_path):
    import rclpy

    path = tmp_path / "monitor.rrd"
    monitor = node_process("monitor", params={
        "sink": "save", "path": str(path), "silence_report": 1.0, "decimation": 1,
        # m = 8, continuous loop: the predicted boundary takes a fraction of a second.
        "sections": 8, "control_period": 0.0, "boundary_b_range": [-1.0, 1.0]})
    monitor.wait_for_graph("monitor", subscribers=MONITOR_TOPICS, timeout=20.0)
    source = _Publisher(rclpy)
    try:
        source.wait_for_subscribers(timeout=10.0)
        time.sleep(1.5)  # past silence_report: every topic is reported missing once
        publish_stream(source.pubs)
        deadline = time.monotonic() + 20.0  # the boundary process runs at nice 19
        while "predicted boundary:" not in monitor.log() and time.monotonic() < deadline:
            time.sleep(0.1)
        time.sleep(0.5)  # the last drain (every 0.1 s)
    finally:
        source.close()
    started = time.monotonic()
    assert monitor.interrupt(timeout=10.0) == 0, monitor.log()
    stop_seconds = time.monotonic() - started
    log = monitor.log()
    assert "Traceback" not in log, log
    for topic in (topics.TRACE, topics.ESTIMATE):
        assert f"{topic}: no message in the first 1 s" in log
    assert "plant/trace: non-finite values x1" in log
    assert "plant/shape: mismatched array lengths x1" in log
    assert "boundary/points: non-finite a or b x1" in log
    assert "detector/estimate: mismatched array lengths x1" in log
    assert stop_seconds < 5.0

    verify_rrd(path)
    rows = rrd_rows(path)
    # a reliable trace: every sample (decimation 1)
    for entity in ("/signals/displacement", "/signals/slope", "/signals/force"):
        assert rows[entity, "Scalars"] == SAMPLES, (entity, rows[entity, "Scalars"])
    # Latched topics keep only the newest value (depth 1): some may be overwritten.
    assert 1 <= rows["/gains/a", "Scalars"] <= SAMPLES // 100
    assert 1 <= rows["/scheduler/growth_rate", "Scalars"] <= SAMPLES // 100 - 1  # first NaN
    assert 1 <= rows["/scheduler/frequency/1", "Scalars"] <= SAMPLES // 100 - 1
    assert rows["/panel/deflection", "LineStrips2D"] == SAMPLES // 100  # all-NaN: empty
    assert rows["/ab_plane/measured/mid10", "Points2D"] == 2
    for entity, archetype in (("/phase_portrait/mid10", "LineStrips2D"),
                              ("/ab_plane/healthy_predicted", "LineStrips2D"),
                              ("/ab_plane/intervals/mid10", "LineStrips2D"),
                              ("/amplitude/mid10", "Points2D"),
                              ("/damage/levels", "BarChart"), ("/damage/best", "BarChart"),
                              ("/damage_map/found", "Points2D"),
                              ("/ab_plane/axes/x_ticks", "Points2D"),
                              ("/events/scheduler", "TextLog"), ("/events/plant", "TextLog"),
                              ("/events/controller", "TextLog"), ("/events/boundary", "TextLog"),
                              ("/events/detector", "TextLog"), ("/events/monitor", "TextLog")):
        assert rows[entity, archetype] >= 1, (entity, archetype)


@pytest.mark.timeout(60)
def test_sigterm_finishes_the_rrd_too(node_process, tmp_path):
    path = tmp_path / "terminated.rrd"
    monitor = node_process("monitor", params={"sink": "save", "path": str(path),
                                              "predict_boundary": False})
    monitor.wait_for_graph("monitor", subscribers=MONITOR_TOPICS, timeout=20.0)
    os.kill(monitor.pid, signal.SIGTERM)
    deadline = time.monotonic() + 10.0
    while monitor.running and time.monotonic() < deadline:
        time.sleep(0.05)
    assert monitor.returncode == 0, monitor.log()
    verify_rrd(path)
    rows = rrd_rows(path)
    assert rows["/events/monitor", "TextLog"] >= 1  # the summary, logged while stopping
    assert rows["/signals/force", "SeriesLines"] == 1  # the styles, logged at the start
