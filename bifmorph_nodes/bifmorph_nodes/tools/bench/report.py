"""The benchmark report: one table of figures against their baselines, as text, JSON, Markdown.

Every figure of ``make bench`` is a ratio to a baseline measured in the same
run (this machine is shared and noisy), so a row carries the value, the
baseline, their ratio and the goal. :func:`machine_info` records what the
numbers were measured on (date, CPUs, load, versions).
"""
from __future__ import annotations

import datetime
import importlib.metadata
import json
import os
import platform
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

#: Distributions whose versions go into the report (the rclpy wheel is
#: ``ros-jazzy-rclpy``; NOTES.md).
VERSIONED_DISTRIBUTIONS = ("numpy", "scipy", "numba", "ros-jazzy-rclpy", "mcap")


def summarize(values: Iterable[float]) -> dict:
    """Median and spread of repeated measurements.

    Returns
    -------
    dict
        ``median``, ``iqr`` (interquartile range), ``min``, ``max``,
        ``repeats`` and the ``values`` themselves.
    """
    data = np.asarray(list(values), dtype=float)
    if data.size == 0:
        raise ValueError("summarize needs at least one value")
    q1, median, q3 = np.percentile(data, [25, 50, 75])
    return {"median": float(median), "iqr": float(q3 - q1), "min": float(data.min()),
            "max": float(data.max()), "repeats": int(data.size),
            "values": [float(v) for v in data]}


def format_spread(summary: dict, fmt: str = ".3g", unit: str = "") -> str:
    """``median [min-max] (n)`` of a :func:`summarize` record (just the value if n = 1)."""
    text = f"{summary['median']:{fmt}}{unit}"
    if summary["repeats"] > 1:
        text += f" [{summary['min']:{fmt}}-{summary['max']:{fmt}}] (n={summary['repeats']})"
    return text


@dataclass(frozen=True)
class Row:
    """One line of the table.

    Attributes
    ----------
    section : str
        Which benchmark (``integrator``, ``ROS loop``, ...).
    figure : str
        What is measured.
    value : str
        The measured value, formatted with its spread.
    baseline : str
        What it is compared with, and that baseline's value.
    ratio : float or None
        ``value / baseline`` in the direction where larger is better.
    goal : str
        The issue's goal for the ratio or value ('' if none).
    met : bool or None
        Whether the goal is met (None: no goal).
    """

    section: str
    figure: str
    value: str
    baseline: str = ""
    ratio: float | None = None
    goal: str = ""
    met: bool | None = None

    @property
    def ratio_text(self) -> str:
        return "" if self.ratio is None else f"{self.ratio:.3g}x"

    @property
    def verdict(self) -> str:
        return {None: "", True: "met", False: "NOT met"}[self.met]


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _version(distribution: str) -> str:
    try:
        return importlib.metadata.version(distribution)
    except importlib.metadata.PackageNotFoundError:
        return "not installed"


def machine_info() -> dict:
    """Date, CPU count and model, load average, Python and library versions."""
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    return {
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "nproc": os.cpu_count(),
        "cpu": _cpu_model(),
        "load_average": [round(v, 2) for v in load],
        "platform": platform.platform(),
        "python": platform.python_version(),
        "versions": {name: _version(name) for name in VERSIONED_DISTRIBUTIONS},
        "rmw": os.environ.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp (default)"),
    }


def machine_line(machine: dict) -> str:
    """The machine record as one line (quoted under the table)."""
    versions = ", ".join(f"{k} {v}" for k, v in machine["versions"].items())
    load = " ".join(f"{v:g}" for v in machine["load_average"])
    return (f"{machine['date']}; {machine['nproc']} x {machine['cpu']}; load average {load} "
            f"(at the end); Python {machine['python']}; {versions}; {machine['rmw']}")


_COLUMNS = ("section", "figure", "value", "baseline", "ratio", "goal", "verdict")


def _cells(row: Row) -> tuple[str, ...]:
    return (row.section, row.figure, row.value, row.baseline, row.ratio_text, row.goal,
            row.verdict)


def format_text(rows: Sequence[Row], machine: dict) -> str:
    """The table as aligned plain text, the machine line under it."""
    table = [_COLUMNS, *(_cells(r) for r in rows)]
    widths = [max(len(line[i]) for line in table) for i in range(len(_COLUMNS))]
    lines = ["  ".join(cell.ljust(w) for cell, w in zip(line, widths, strict=True)).rstrip()
             for line in table]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join([*lines, "", "machine: " + machine_line(machine)])


def _markdown_cell(text: str) -> str:
    return text.replace("|", "\\|")


def format_markdown(rows: Sequence[Row], machine: dict, notes: Sequence[str] = ()) -> str:
    """The table as GitHub Markdown, with the machine line and notes."""
    lines = ["| " + " | ".join(_COLUMNS) + " |", "|" + "---|" * len(_COLUMNS)]
    lines += ["| " + " | ".join(_markdown_cell(c) for c in _cells(r)) + " |" for r in rows]
    lines += ["", f"Machine: {machine_line(machine)}"]
    if notes:
        lines += ["", *(f"- {note}" for note in notes)]
    return "\n".join(lines) + "\n"


def write_report(output_dir: str | os.PathLike, rows: Sequence[Row], machine: dict,
                 details: dict, notes: Sequence[str] = ()) -> tuple[Path, Path]:
    """Write ``bench.json`` (rows, machine, every detail) and ``bench.md``; return both paths."""
    directory = Path(output_dir)
    directory.mkdir(parents=True, exist_ok=True)
    json_path, md_path = directory / "bench.json", directory / "bench.md"
    json_path.write_text(json.dumps(
        {"machine": machine, "rows": [asdict(r) for r in rows], "notes": list(notes),
         "details": details}, indent=2, default=_jsonable) + "\n")
    md_path.write_text("# bifmorph benchmarks (`make bench`)\n\n"
                       + format_markdown(rows, machine, notes))
    return json_path, md_path


def _jsonable(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"{type(value).__name__} is not JSON serializable")


def bench_main(module_doc: str, run, format_table, *, prog: str, quick_help: str,
               argv=None) -> int:
    """``python -m bifmorph_nodes.tools.bench.<name> [--quick] [--json]`` for one benchmark."""
    import argparse

    parser = argparse.ArgumentParser(prog=prog, description=module_doc.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help=quick_help)
    parser.add_argument("--json", action="store_true", help="print the report as JSON")
    args = parser.parse_args(argv)
    report = run(quick=args.quick)
    print(json.dumps(report, indent=2) if args.json else format_table(report))
    return 0
