"""``bifmorph bag info | analyze``: offline summary and re-analysis of a recorded bag.

ROS-free (reads with the mcap library, decodes with mcap_ros2). A missing
path exits with code 2, a truncated or corrupt bag with code 1, each with
one line; ``--recover`` reads the complete chunks of an unfinished file.
"""
from __future__ import annotations

import json
import time

from ..bag.qos import describe_profile
from ..bag.reader import BagSummary, open_bag
from ..core.validation import require_positive


def register(subparsers) -> None:
    parser = subparsers.add_parser("bag", help="summarize or re-analyze a recorded bag",
                                   description=__doc__.split("\n\n")[0])
    verbs = parser.add_subparsers(dest="verb", required=True, metavar="VERB")
    info = verbs.add_parser("info", help="files, duration, topics, counts, QoS, compression")
    analyze = verbs.add_parser(
        "analyze", help="recorded boundary points and estimates vs. a re-detection from the "
                        "recorded samples and gains (exit 3 if they disagree)")
    for verb in (info, analyze):
        verb.add_argument("bag", help="bag directory or .mcap file")
        verb.add_argument("--json", action="store_true", help="print JSON")
        verb.add_argument("--recover", action="store_true",
                          help="read the complete chunks of an unfinished (killed) bag")
    analyze.add_argument("--identify", action="store_true", default=None,
                         help="re-run the identification even without a recorded estimate")
    analyze.add_argument("--settle", type=float, default=None,
                         help="time discarded after each gains change (tau; default: the "
                              "scheduler's)")
    info.set_defaults(func=run_info)
    analyze.set_defaults(func=run_analyze)


def _stamp(nanoseconds: int) -> str:
    seconds, rest = divmod(nanoseconds, 1_000_000_000)
    return (time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime(seconds))
            + f".{rest // 1_000_000:03d} UTC ({seconds}.{rest:09d})")


def _size(size: int) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if size < 1024 or unit == "GiB":
            return f"{size:.1f} {unit}" if unit != "B" else f"{size} B"
        size /= 1024
    return ""


def summary_dict(summary: BagSummary) -> dict:
    """The JSON form of ``bifmorph bag info``."""
    return {
        "path": str(summary.path),
        "storage_identifier": "mcap",
        "message_count": summary.message_count,
        "start_ns": summary.start,
        "end_ns": summary.end,
        "duration_s": summary.duration / 1e9,
        "compression": list(summary.compression),
        "recovered": summary.recovered,
        "problems": list(summary.problems),
        "files": [{"path": str(f.path), "size": f.size, "finished": f.finished,
                   "profile": f.profile, "message_count": f.message_count,
                   "start_ns": f.start, "end_ns": f.end, "chunk_count": f.chunk_count,
                   "compression": list(f.compression), "problem": f.problem}
                  for f in summary.files],
        "topics": [{"name": t.name, "type": t.type, "message_count": t.message_count,
                    "serialization_format": "cdr",
                    "offered_qos_profiles": list(t.offered_qos_profiles),
                    "type_description_hash": t.type_description_hash}
                   for t in summary.topics],
    }


def format_summary(summary: BagSummary) -> str:
    """The text form of ``bifmorph bag info`` (laid out like ``ros2 bag info``)."""
    files = summary.files
    lines = [f"Files:             {files[0].path.name}"]
    lines += [f"                   {f.path.name}" for f in files[1:]]
    lines += [
        f"Bag size:          {_size(sum(f.size for f in files))}",
        "Storage id:        mcap (profile " + ", ".join(sorted({f.profile for f in files}))
        + ")",
        f"Duration:          {summary.duration / 1e9:.9f} s",
        f"Start:             {_stamp(summary.start)}",
        f"End:               {_stamp(summary.end)}",
        f"Messages:          {summary.message_count}",
        f"Chunk compression: {', '.join(summary.compression) or 'none'}",
    ]
    for index, topic in enumerate(sorted(summary.topics, key=lambda t: t.name)):
        qos = "; ".join(describe_profile(p) for p in topic.offered_qos_profiles) or "unknown"
        label = "Topic information: " if index == 0 else "                   "
        lines.append(f"{label}Topic: {topic.name} | Type: {topic.type} | "
                     f"Count: {topic.message_count} | Serialization Format: cdr | QoS: {qos}")
    for f in files:
        state = "finished" if f.finished else "UNFINISHED (recovered)"
        lines.append(f"File {f.path.name}: {_size(f.size)}, {f.chunk_count} chunks, "
                     f"{f.message_count} messages, {state}")
    lines += [f"Problem:           {problem}" for problem in summary.problems]
    return "\n".join(lines)


def run_info(args) -> int:
    summary = open_bag(args.bag, recover=args.recover).summary()
    print(json.dumps(summary_dict(summary), indent=2) if args.json else format_summary(summary))
    return 0


def run_analyze(args) -> int:
    from ..bag.analysis import analyze_bag, format_analysis

    if args.settle is not None:
        require_positive("--settle", args.settle, allow_zero=True)
    result = analyze_bag(open_bag(args.bag, recover=args.recover), settle=args.settle,
                         identify=args.identify)
    print(json.dumps(result.as_dict(), indent=2) if args.json else format_analysis(result))
    return 0 if result.consistent else 3
