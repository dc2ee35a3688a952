"""The recorder: messages per second recorded during the closed loop, and offline throughput.

Run ``python -m bifmorph_nodes.tools.bench.recorder [--quick] [--json]``.

Online: the benchmark loop of :mod:`.ros_loop` (controller + plant in
lockstep) with the installed ``recorder`` as a third process, interleaved
with the same loop without it (the baseline: what recording costs the
loop). The loop is stopped controller first, so the plant's last sample is
known (its stop line in the log); the bag is then read back
(:mod:`bag.reader`) and every ``sensor/sample`` step from the first recorded
one to the plant's last must be there: a missing step is a drop, and so is
a gap in the ``actuator/command`` steps. The plant's repeats of its last
sample (its watchdog says it again every 50 ms once the stopped controller
no longer answers) are copies, counted apart against the number the plant
logs: the last of them may die with the plant's process. The recorder's own
count (publisher sequence numbers, every topic) is reported beside.

Offline: the messages of that bag, replayed (times shifted) to a fixed
count, written by :class:`bag.writer.BagWriter` and by the raw
``mcap.writer.Writer`` with the same chunk size and compression to a plain
file, interleaved, in the same run.
"""
from __future__ import annotations

import argparse
import contextlib
import json
import os
import re
import shutil
import signal
import sys
import tempfile
import time
from pathlib import Path

from mcap.writer import Writer

from ...bag.reader import Bag
from ...bag.schema import full_definition
from ...bag.writer import COMPRESSIONS, DEFAULT_CHUNK_SIZE, BagWriter, WriterOptions
from ..testing import NodeProcess
from .report import Row, format_spread, summarize
from .ros_loop import (
    GRAPH_TIMEOUT,
    StatusProbe,
    loop_processes,
    measure_loop,
    private_domain,
    retried,
    start_loop,
)

#: The plant's stop line carries its last sample and its repeats (plant_node.destroy_node).
PLANT_LAST_STEP = re.compile(r"plant stopping at t=\S+ \(step (\d+)\)")
PLANT_REPEATS = re.compile(r"(\d+) samples repeated")
#: The recorder's closing line carries its own drop count, total and per topic.
RECORDER_DROPPED = re.compile(r"finished: \d+ messages, (\d+) dropped")
RECORDER_TOPIC_DROPPED = re.compile(r"(/\S+) \d+ \((\d+) dropped\)")
#: Seconds between stopping the controller and the plant: the last sample
#: reaches the recorder, and the plant's 1 s command timeout has not fired.
STALL_GRACE = 0.4
#: Compression of both writers offline (the recorder's default).
COMPRESSION = "zstd"


def _steps(messages, msg_class) -> list[int]:
    from rclpy.serialization import deserialize_message

    return [deserialize_message(m.data, msg_class).step for m in messages]


@retried
def record_loop(log_dir: Path, bag_dir: Path, warmup: float, duration: float) -> dict:
    """Plant + controller + recorder; counts read back from the bag against the plant's."""
    from bifmorph_msgs.msg import ActuatorCommand, SensorSample

    shutil.rmtree(bag_dir, ignore_errors=True)  # a failed first attempt's bag
    with private_domain() as domain_id, StatusProbe(domain_id) as probe:
        controller, plant = loop_processes(domain_id, log_dir)
        recorder = NodeProcess("recorder", params={"bag_name": str(bag_dir), "status_period": 0.0},
                               domain_id=domain_id, log_path=log_dir / "recorder.log")
        try:
            start_loop([controller, plant])
            recorder.start()
            recorder.wait_for_graph("recorder", subscribers=["/sensor/sample",
                                                             "/actuator/command"],
                                    timeout=GRAPH_TIMEOUT)
            rate = probe.rate(warmup, duration)
            controller.interrupt()
            time.sleep(STALL_GRACE)
            plant.interrupt()
            recorder.interrupt(timeout=10.0)
        finally:
            for process in (recorder, plant, controller):
                process.close()
    last_step, plant_repeats, recorder_dropped = (
        int(_logged(pattern, process)) for pattern, process in (
            (PLANT_LAST_STEP, plant), (PLANT_REPEATS, plant), (RECORDER_DROPPED, recorder)))
    bag = Bag(bag_dir)
    messages = list(bag.messages())
    per_topic: dict[str, int] = {}
    for m in messages:
        per_topic[m.topic] = per_topic.get(m.topic, 0) + 1
    samples = _steps((m for m in messages if m.topic == "/sensor/sample"), SensorSample)
    commands = _steps((m for m in messages if m.topic == "/actuator/command"), ActuatorCommand)
    sample_drops = len(set(range(samples[0], last_step + 1)) - set(samples))
    command_drops = len(set(range(commands[0], commands[-1] + 1)) - set(commands))
    start, end = rate["window_ns"]
    in_window = sum(start <= m.log_time < end for m in messages)
    return {"loop": rate, "messages": len(messages), "per_topic": per_topic,
            "messages_in_window": in_window,
            "messages_per_second": in_window / ((end - start) * 1e-9),
            "first_sample": samples[0], "last_sample": samples[-1], "plant_last_step": last_step,
            "sample_repeats": {"plant": plant_repeats,
                               "recorded": len(samples) - len(set(samples))},
            "sample_drops": sample_drops,
            "command_drops": command_drops, "drops": sample_drops + command_drops,
            "recorder_dropped": recorder_dropped,
            "recorder_dropped_per_topic": {
                topic: int(count)
                for topic, count in RECORDER_TOPIC_DROPPED.findall(recorder.log())}}


def _logged(pattern: re.Pattern, process: NodeProcess) -> str:
    """The first group of ``pattern`` in the process's log (RuntimeError if absent)."""
    match = pattern.search(process.log())
    if match is None:
        raise RuntimeError(f"{' '.join(process.command)} did not log {pattern.pattern!r}:\n"
                           f"{process.log()[-2000:]}")
    return match.group(1)


def replayed(messages, count: int) -> list[tuple]:
    """``count`` messages ``(topic, data, log_time, publish_time, seq)``, the bag repeated."""
    span = messages[-1].log_time - messages[0].log_time + 1
    out = []
    while len(out) < count:
        shift = (len(out) // len(messages)) * span
        out.extend((m.topic, m.data, m.log_time + shift, m.publish_time + shift, m.sequence)
                   for m in messages[: count - len(out)])
    return out


def _write_bag(directory: Path, topics: dict, batch) -> float:
    writer = BagWriter(directory, WriterOptions(compression=COMPRESSION,
                                                chunk_size=DEFAULT_CHUNK_SIZE))
    for name, type_name in topics.items():
        writer.add_topic(name, type_name)
    start = time.perf_counter()
    for message in batch:
        writer.write(*message)
    writer.close()
    return time.perf_counter() - start


def _write_raw(path: Path, topics: dict, batch) -> float:
    with open(path, "wb") as stream:
        writer = Writer(stream, chunk_size=DEFAULT_CHUNK_SIZE,
                        compression=COMPRESSIONS[COMPRESSION])
        writer.start(profile="ros2", library="raw mcap")
        channels, schemas = {}, {}
        for name, type_name in topics.items():
            if type_name not in schemas:
                schemas[type_name] = writer.register_schema(
                    type_name, "ros2msg", full_definition(type_name).encode())
            channels[name] = writer.register_channel(name, "cdr", schemas[type_name])
        start = time.perf_counter()
        for topic, data, log_time, publish_time, sequence in batch:
            writer.add_message(channels[topic], log_time, data, publish_time,
                               sequence & 0xFFFFFFFF)
        writer.finish()
        return time.perf_counter() - start


def offline_throughput(bag_dir: Path, work_dir: Path, count: int, repeats: int) -> dict:
    """BagWriter against the raw mcap Writer on the same messages, interleaved."""
    bag = Bag(bag_dir)
    messages = list(bag.messages())
    topics = {t.name: t.type for t in bag.summary().topics}
    batch = replayed(messages, count)
    megabytes = sum(len(m[1]) for m in batch) / 1e6
    seconds = {"bag writer": [], "raw mcap": []}
    for i in range(repeats):
        seconds["bag writer"].append(_write_bag(work_dir / f"bag{i}", topics, batch))
        seconds["raw mcap"].append(_write_raw(work_dir / f"raw{i}.mcap", topics, batch))
    rates = {k: summarize(count / s for s in v) for k, v in seconds.items()}
    ratio = summarize(r / b for r, b in zip(seconds["raw mcap"], seconds["bag writer"],
                                            strict=True))
    return {"messages": count, "payload_mb": megabytes, "compression": COMPRESSION,
            "chunk_size": DEFAULT_CHUNK_SIZE, "messages_per_second": rates,
            "mb_per_second": {k: summarize(megabytes / s for s in v)
                              for k, v in seconds.items()},
            "ratio": ratio}


def run(quick: bool = False, log_dir: str | os.PathLike | None = None) -> dict:
    """Online rounds (loop with recorder / loop without) and the offline comparison.

    Parameters
    ----------
    quick : bool
        One round of 1.5 s and 30,000 messages offline (~25 s); the full run
        is two rounds of 5 s and 100,000 messages, 5 repeats (~1 min).
    """
    rounds, warmup, duration = (1, 1.0, 1.5) if quick else (2, 1.0, 5.0)
    count, repeats = (30_000, 3) if quick else (100_000, 5)
    with contextlib.ExitStack() as stack:
        work = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="bench-recorder-")))
        logs = Path(log_dir) if log_dir is not None else work / "logs"
        logs.mkdir(parents=True, exist_ok=True)
        online, baseline = [], []
        for i in range(rounds):
            baseline.append(measure_loop(logs, warmup, duration))
            online.append(record_loop(logs, work / f"online{i}", warmup, duration))
        offline = offline_throughput(work / f"online{rounds - 1}", work, count, repeats)
    loop_ratio = summarize(r["loop"]["steps_per_second"] / b["steps_per_second"]
                           for r, b in zip(online, baseline, strict=True))
    return {"quick": quick, "rounds": rounds, "window_s": duration,
            "recorded_per_second": summarize(r["messages_per_second"] for r in online),
            "drops": sum(r["drops"] for r in online),
            "recorder_dropped": sum(r["recorder_dropped"] for r in online),
            "loop_with_recorder": summarize(r["loop"]["steps_per_second"] for r in online),
            "loop_without_recorder": summarize(b["steps_per_second"] for b in baseline),
            "loop_ratio": loop_ratio, "online": online, "baseline": baseline,
            "offline": offline}


def table_rows(report: dict) -> list[Row]:
    """Rows of the bench table."""
    offline = report["offline"]
    per_topic = report["online"][-1]["per_topic"]
    recorded = sum(per_topic.values())
    loop_share = (per_topic.get("/sensor/sample", 0) + per_topic.get("/actuator/command", 0)) \
        / recorded
    return [
        Row("recorder", f"recorded msgs/s during the loop (all topics; {loop_share:.0%} "
            "sample + command)", format_spread(report["recorded_per_second"], ".0f"),
            goal="zero drops", met=report["drops"] == 0,
            baseline=f"{report['drops']} samples or commands missing, all rounds (the "
                     f"recorder's own count, every topic: {report['recorder_dropped']}"
                     f"{_by_topic(report)}); {recorded} msgs in the last run"),
        Row("recorder", "loop steps/s with the recorder",
            format_spread(report["loop_with_recorder"], ".0f"),
            f"without: {format_spread(report['loop_without_recorder'], '.0f')}",
            report["loop_ratio"]["median"]),
        Row("recorder", f"offline BagWriter msgs/s ({offline['messages']} msgs, "
            f"{offline['compression']}, {offline['chunk_size'] // 1024} KiB chunks)",
            format_spread(offline["messages_per_second"]["bag writer"], ".3g"),
            f"raw mcap Writer {format_spread(offline['messages_per_second']['raw mcap'], '.3g')}",
            offline["ratio"]["median"]),
    ]


def _by_topic(report: dict) -> str:
    """`` (on /topic: n, ...)`` of the recorder's own drops over all rounds, if any."""
    totals: dict[str, int] = {}
    for run in report["online"]:
        for topic, count in run["recorder_dropped_per_topic"].items():
            totals[topic] = totals.get(topic, 0) + count
    return f" on {', '.join(f'{t}: {n}' for t, n in sorted(totals.items()))}" if totals else ""


def format_table(report: dict) -> str:
    lines = []
    for row in table_rows(report):
        lines.append(f"{row.figure}: {row.value}   {row.baseline}   {row.ratio_text}")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bifmorph_nodes.tools.bench.recorder",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="one short round (~25 s)")
    parser.add_argument("--json", action="store_true", help="print the report as JSON")
    args = parser.parse_args(argv)
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    report = run(quick=args.quick)
    print(json.dumps(report, indent=2) if args.json else format_table(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
