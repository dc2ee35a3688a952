"""The plant's batched trace for the monitor (issue 16): the rows of answered samples,
cut into one ``SensorTrace`` per ``trace_batch``, equal to what the loop exchanged."""
from __future__ import annotations

import pytest

from bifmorph_msgs.msg import ActuatorCommand, SensorSample, SensorTrace
from bifmorph_nodes.core.validation import ParameterError
from bifmorph_nodes.ros import topics
from bifmorph_nodes.ros.trace import TraceBuffer

H = 0.001


def test_batches_are_full_runs_of_consecutive_steps():
    buffer = TraceBuffer(3, H)
    out = [buffer.add(k, k * H, 0.1 * k, -0.1 * k, float(k)) for k in range(7)]
    full = [msg for msg in out if msg is not None]
    assert [msg.first_step for msg in full] == [0, 3] and len(buffer) == 1
    assert list(full[1].displacement) == pytest.approx([0.3, 0.4, 0.5])
    assert list(full[1].force) == [3.0, 4.0, 5.0] and full[1].first_time == 3 * H
    # a reset plant starts again at step 0: the run so far goes out on its own
    cut = buffer.add(0, 0.0, 0.0, 0.0, 0.0)
    assert cut.first_step == 6 and list(cut.slope) == pytest.approx([-0.6])
    last = buffer.take()
    assert last.first_step == 0 and len(last.displacement) == 1
    assert buffer.take() is None
    with pytest.raises(ParameterError, match="trace_batch must be an integer >= 1, got 0"):
        TraceBuffer(0, H)


@pytest.mark.timeout(120)
def test_the_plant_traces_every_answered_sample_with_its_force(node_process, probe):
    batch, answered = 25, 80
    plant = node_process("plant", params={"control_period": H, "command_timeout": 60.0,
                                          "trace_batch": batch})
    plant.wait_for_graph("plant", publishers=[topics.SENSOR, topics.TRACE],
                         subscribers=[topics.COMMAND], timeout=60.0)
    samples = probe.collect(SensorSample, topics.SENSOR, topics.LOOP_QOS)
    traces = probe.collect(SensorTrace, topics.TRACE, topics.MONITOR_QOS)
    commands = probe.publisher(ActuatorCommand, topics.COMMAND, topics.LOOP_QOS)
    probe.wait_for_subscribers(commands)
    for step in range(answered):
        assert probe.spin_until(lambda s=step: any(m.step == s for m in samples)), step
        commands.publish(ActuatorCommand(step=step, force=1e-3 * step))
    assert probe.spin_until(lambda: len(traces) == answered // batch), len(traces)
    by_step = {m.step: m for m in samples}
    for trace in traces:
        assert len(trace.displacement) == len(trace.slope) == len(trace.force) == batch
        assert trace.control_period == H and trace.sensor_location == by_step[0].sensor_location
        for i in range(batch):
            sample = by_step[trace.first_step + i]
            assert trace.displacement[i] == sample.displacement  # the same float, not a copy
            assert trace.slope[i] == sample.slope
            assert trace.force[i] == 1e-3 * sample.step
        assert trace.first_time == by_step[trace.first_step].sim_time
    assert [t.first_step for t in traces] == [0, 25, 50]  # the last 5 answered wait
