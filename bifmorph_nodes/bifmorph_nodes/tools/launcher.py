"""Start the node set as separate processes and stop all of them cleanly.

The equivalent, where ros2cli/launch are not installable, of::

    ros2 launch bifmorph_nodes bifmorph.launch.py

Each node runs as its own process (as on a rig, any of them could run on
another host) with the installed defaults ``config/bifmorph.yaml`` plus an
optional scenario file and overrides. Output lines are relayed with the
node's name in front. Ctrl-C (or SIGTERM) sends SIGINT to the plant, then to
every other node, waits for them to finish their files, then escalates to
SIGTERM and SIGKILL.

Usage::

    python -m bifmorph_nodes.tools.launcher [--scenario mid10] [--without monitor]
        [-p plant.control_period=0.001] [--bag-dir out/bag]
"""
from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from ..bag.selection import TopicSelection
from ..core.validation import ParameterError
from ..ros import topics
from .scenarios import HEALTHY, installed_config_dir, scenario_files
from .testing import resolve_executable, ros_arguments

#: Nodes of the full set, in start order (the plant last; its first sample
#: waits for the controller and, when it runs, the recorder: ``wait_for_recorders``).
#: Every node but the plant runs on the plant's ``/clock`` (config/bifmorph.yaml).
NODE_SET = ("recorder", "monitor", "detector", "scheduler", "controller", "plant")
#: Nodes stopped before the others: the loop's source.
STOP_FIRST = ("plant",)
#: Seconds a node gets to exit after SIGINT before SIGTERM, then as long before SIGKILL.
#: Measured on 2 cores at load > 20: the plant's interpreter finalization alone took 4 s
#: after its last log line, beyond launch's default 5 s; a node that exits sooner waits
#: for nothing (the ros2 launch file gives launch's sigterm/sigkill timeouts this value).
STOP_GRACE = 20.0


def config_path(name: str) -> Path:
    """Path of an installed config file, e.g. ``config_path('bifmorph.yaml')``."""
    return installed_config_dir() / name


@dataclass
class NodeSpec:
    """One node of a launch: executable, parameter files and overrides."""

    executable: str
    params_files: list[Path] = field(default_factory=list)
    params: dict = field(default_factory=dict)

    def command(self) -> list[str]:
        # node-qualified ("plant:name:=value"): a bare -p loses against the node's
        # own section of a params file
        args = ros_arguments(params={f"{self.executable}:{name}": value
                                     for name, value in self.params.items()})
        files = []
        for path in self.params_files:
            files += ["--params-file", str(path)]
        if files:
            args = ["--ros-args", *files, *args[1:]]
        return [resolve_executable(self.executable), *args]


class Launch:
    """A running node set. Use as a context manager; :meth:`stop` is idempotent."""

    def __init__(self, nodes: list[NodeSpec], *, log_dir: Path | None = None,
                 echo: bool = True, env: dict | None = None):
        self.nodes = nodes
        self.log_dir = log_dir
        self.echo = echo
        self.env = {**os.environ, **(env or {})}
        self.processes: dict[str, subprocess.Popen] = {}
        self._threads: list[threading.Thread] = []

    def __enter__(self) -> "Launch":
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    def start(self) -> None:
        """Start every node; a node that fails to start stops the others."""
        if self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
        try:
            for spec in self.nodes:
                process = subprocess.Popen(spec.command(), stdout=subprocess.PIPE,
                                           stderr=subprocess.STDOUT, env=self.env,
                                           start_new_session=True, text=True, bufsize=1)
                self.processes[spec.executable] = process
                thread = threading.Thread(target=self._relay, args=(spec.executable, process),
                                          daemon=True)
                thread.start()
                self._threads.append(thread)
        except BaseException:
            self.stop()
            raise

    def _relay(self, name: str, process: subprocess.Popen) -> None:
        log = open(self.log_dir / f"{name}.log", "w") if self.log_dir else None
        try:
            for line in process.stdout:
                if log:
                    log.write(line)
                    log.flush()
                if self.echo:
                    sys.stdout.write(f"[{name}] {line}")
                    sys.stdout.flush()
        finally:
            if log:
                log.close()

    def exited(self) -> dict[str, int]:
        """Nodes that have exited, with their exit codes."""
        return {name: p.returncode for name, p in self.processes.items()
                if p.poll() is not None}

    def stop(self, grace: float = STOP_GRACE) -> dict[str, int]:
        """Stop the plant, then every other node (reverse start order).

        The loop's source goes first, so the observers (the recorder above all)
        still get its last sample and that sample's answer. Each stage gets
        SIGINT, escalated to SIGTERM and SIGKILL after ``grace`` s each.
        """
        first = {name: p for name, p in self.processes.items() if name in STOP_FIRST}
        rest = {name: p for name, p in self.processes.items() if name not in STOP_FIRST}
        for stage in (first, rest):
            self._stop(list(reversed(stage.values())), grace)
        for thread in self._threads:
            thread.join(timeout=1.0)
        return {name: p.returncode for name, p in self.processes.items()}

    @staticmethod
    def _stop(processes: list[subprocess.Popen], grace: float) -> None:
        for signum in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            alive = [p for p in processes if p.poll() is None]
            for process in alive:
                try:
                    os.killpg(process.pid, signum)
                except ProcessLookupError:
                    pass
            deadline = time.monotonic() + grace
            for process in alive:
                try:
                    process.wait(timeout=max(0.0, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    pass
            if all(p.poll() is not None for p in processes):
                break


def default_node_set(*, scenario: str = HEALTHY, without=(), overrides: dict | None = None
                     ) -> list[NodeSpec]:
    """The full node set with the installed defaults, a scenario and overrides.

    ``overrides`` maps ``"node.parameter"`` to a value.

    Raises
    ------
    UnknownScenarioError
        For a scenario without a ``config/scenario_<name>.yaml`` (before any node starts).
    """
    files = scenario_files(scenario, installed_config_dir(), argument="--scenario")
    per_node: dict[str, dict] = {}
    for key, value in (overrides or {}).items():
        node, _, name = key.partition(".")
        if node not in NODE_SET or not name:
            raise SystemExit(f"override {key!r} must be NODE.PARAMETER with NODE one of "
                             f"{', '.join(NODE_SET)}")
        per_node.setdefault(node, {})[name] = value
    names = [name for name in NODE_SET if name not in without]
    if "recorder" in names and _records_the_loop(per_node.get("recorder", {})):
        # the bag holds the run from sample 0
        per_node["plant"] = {"wait_for_recorders": ["recorder"], **per_node.get("plant", {})}
    if "scheduler" in names and per_node.get("plant", {}).get("mode", "lockstep") == "lockstep":
        # without a lease the controller answers every sample and can run ahead of the
        # scheduler's first gains, which then take effect late (a kick missed its window)
        per_node["controller"] = {"wait_for_lease": True, **per_node.get("controller", {})}
    return [NodeSpec(name, list(files), per_node.get(name, {})) for name in names]


def _records_the_loop(recorder: dict) -> bool:
    """Whether a recorder with these parameters records every topic the plant gates on.

    A recorder told to leave some of them out (e.g. the end-to-end tests' bags without
    samples) never subscribes to them, so the plant must not wait for it.
    """
    defaults = TopicSelection()
    selection = TopicSelection(recorder.get("include", defaults.include),
                               recorder.get("exclude", defaults.exclude))
    return all(selection.matches(topic if topic.startswith("/") else f"/{topic}")
               for topic in topics.RECORDED_FROM_START)


def _parse_override(text: str):
    key, sep, value = text.partition("=")
    if not sep:
        raise argparse.ArgumentTypeError(f"expected NODE.PARAMETER=VALUE, got {text!r}")
    import yaml  # the same typing rules as `-p name:=value`
    return key, yaml.safe_load(value)


def main(argv=None) -> int:
    """Run the node set until Ctrl-C or until every node has exited."""
    parser = argparse.ArgumentParser(prog="python -m bifmorph_nodes.tools.launcher",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default=HEALTHY,
                        help="healthy, or a config/scenario_<name>.yaml (e.g. mid10, quarter10)")
    parser.add_argument("--without", action="append", default=[], choices=NODE_SET,
                        help="leave a node out (repeatable)")
    parser.add_argument("-p", dest="overrides", action="append", default=[],
                        type=_parse_override, metavar="NODE.PARAM=VALUE")
    parser.add_argument("--log-dir", type=Path, default=None)
    args = parser.parse_args(argv)
    try:
        nodes = default_node_set(scenario=args.scenario, without=args.without,
                                 overrides=dict(args.overrides))
    except ParameterError as error:
        parser.error(str(error))  # exit 2 before any node starts
    signal.signal(signal.SIGTERM, signal.default_int_handler)  # SIGTERM stops like Ctrl-C
    with Launch(nodes, log_dir=args.log_dir) as launch:
        try:
            while len(launch.exited()) < len(nodes):
                time.sleep(0.2)
        except KeyboardInterrupt:
            print("[launcher] stopping the node set", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
