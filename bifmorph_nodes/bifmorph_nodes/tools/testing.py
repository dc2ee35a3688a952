"""Start bifmorph executables as their own processes, for tests and tools.

Not a test module: the helpers used by ``tests/conftest.py`` (and by anything
else that needs a node running as a separate process on a private ROS
domain). It uses rclpy, so nothing in ``bifmorph_nodes.core`` may import it.

Typical use, with ``scripts/env.sh`` sourced (so the installed executables in
``ros_ws/install/bifmorph_nodes/lib/bifmorph_nodes`` are on ``PATH``)::

    with NodeProcess('plant', params={'control_period': 0.001},
                     domain_id=17, log_path=tmp_path / 'plant.log') as plant:
        plant.wait_for_graph('plant', publishers=['/sensor'], timeout=10.0)
        ...
        assert plant.interrupt(timeout=2.0) == 0
"""

from __future__ import annotations

import fcntl
import itertools
import json
import math
import numbers
import os
import re
import shutil
import signal
import subprocess
import tempfile
import time
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

#: Seconds between two looks at the ROS graph in :meth:`NodeProcess.wait_for_graph`.
GRAPH_POLL_INTERVAL = 0.05

#: Seconds between two looks at the captured output in :meth:`NodeProcess.wait_for_log`.
LOG_POLL_INTERVAL = 0.05

#: Default time allowed for a node to exit after SIGINT (issue 2: "exits cleanly
#: on SIGINT within 2 s").
DEFAULT_INTERRUPT_TIMEOUT = 2.0

#: Default time allowed for a node to appear on the graph with its endpoints.
#: Starting Python and rclpy takes ~0.5 s here; discovery ~60 ms (NOTES.md).
DEFAULT_GRAPH_TIMEOUT = 15.0

#: Largest ROS domain id that is safe with Fast DDS on Linux (port range).
MAX_DOMAIN_ID = 101


#: Lock files that keep concurrent test and bench runs on distinct ROS domains.
DOMAIN_LOCK_DIR = Path(tempfile.gettempdir()) / 'bifmorph-ros-domains'
_domain_counter = itertools.count()


def acquire_domain() -> tuple[int, int]:
    """Lock a free ROS domain id in 1..MAX_DOMAIN_ID; returns it and the lock's fd.

    A new id each time (a stale participant of the last run never shares the
    domain); ``os.close(fd)`` releases it.
    """
    DOMAIN_LOCK_DIR.mkdir(parents=True, exist_ok=True)
    start = (os.getpid() * 7 + next(_domain_counter)) % MAX_DOMAIN_ID
    for offset in range(MAX_DOMAIN_ID):
        domain_id = (start + offset) % MAX_DOMAIN_ID + 1
        fd = os.open(DOMAIN_LOCK_DIR / f'{domain_id}.lock', os.O_CREAT | os.O_RDWR, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            continue
        return domain_id, fd
    raise RuntimeError(f'all ROS domain ids 1..{MAX_DOMAIN_ID} are in use by other runs')


class NodeProcessError(RuntimeError):
    """A node process failed to start, to show up on the graph, or to stop.

    ``log`` holds the process's captured stdout and stderr (also in the message).
    """

    def __init__(self, message: str, *, log: str = '') -> None:
        super().__init__(f'{message}\n--- captured output ---\n{log}' if log else message)
        self.log = log


def format_parameter_value(name: str, value: object) -> str:
    """Return ``value`` written as the YAML that ``-p name:=value`` expects.

    Parameters
    ----------
    name
        Parameter name, only used in error messages.
    value
        A bool, integer, real number (numpy scalars included), string, or a
        non-empty list/tuple of one of those.

    Raises
    ------
    ValueError
        If the value has a type a ROS parameter cannot hold.
    """
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, numbers.Integral):
        return str(int(value))
    if isinstance(value, numbers.Real):
        real = float(value)
        if math.isnan(real):
            return '.nan'
        if math.isinf(real):
            return '.inf' if real > 0 else '-.inf'
        return repr(real)
    if isinstance(value, str):
        # A JSON string is a double-quoted YAML scalar: always parsed as a string.
        return json.dumps(value)
    if isinstance(value, (list, tuple)):
        if not value:
            raise ValueError(
                f'parameter {name!r}: an empty list has no ROS parameter type; '
                f'use a params file')
        return '[' + ', '.join(format_parameter_value(name, item) for item in value) + ']'
    raise ValueError(
        f'parameter {name!r} must be a bool, int, float, str or a non-empty list of '
        f'those, got {type(value).__name__} {value!r}')


def ros_arguments(
    *,
    params: Mapping[str, object] | None = None,
    params_file: str | os.PathLike | None = None,
    node_name: str | None = None,
    extra: Sequence[str] = (),
) -> list[str]:
    """Return the ``--ros-args ...`` part of a node's command line.

    ``params`` become ``-p name:=value`` pairs (see :func:`format_parameter_value`),
    ``params_file`` becomes ``--params-file PATH`` (applied first, so ``params``
    override it), ``node_name`` remaps the node's name (``-r __node:=NAME``).
    Returns an empty list when there is nothing to pass.
    """
    arguments: list[str] = []
    if params_file is not None:
        arguments += ['--params-file', os.fspath(params_file)]
    for name, value in (params or {}).items():
        arguments += ['-p', f'{name}:={format_parameter_value(name, value)}']
    if node_name is not None:
        arguments += ['-r', f'__node:={node_name}']
    arguments += list(extra)
    return ['--ros-args', *arguments] if arguments else []


def resolve_executable(executable: str | os.PathLike, *, path: str | None = None) -> str:
    """Return the absolute path of ``executable`` (a name on ``PATH`` or a path).

    Raises
    ------
    NodeProcessError
        If it is not found or not executable; the message says where it looked.
    """
    text = os.fspath(executable)
    if os.sep in text:
        if os.path.isfile(text) and os.access(text, os.X_OK):
            return os.path.abspath(text)
        raise NodeProcessError(f'executable {text!r} does not exist or is not executable')
    found = shutil.which(text, path=path)
    if found is None:
        raise NodeProcessError(
            f'executable {text!r} not found on PATH; the node executables are installed in '
            f'ros_ws/install/bifmorph_nodes/lib/bifmorph_nodes (run `make setup` and '
            f'`source scripts/env.sh`)')
    return found


def _qualify(name: str, namespace: str) -> str:
    """Return the fully qualified form of a topic or service name."""
    if name.startswith('/'):
        return name
    return f'{namespace.rstrip("/")}/{name}'


class NodeProcess:
    """One executable run as its own process on a chosen ROS domain.

    Parameters
    ----------
    executable
        Name of an installed executable (looked up on ``PATH``, e.g. ``plant``)
        or a path to an executable file.
    params
        Parameters passed as ``--ros-args -p name:=value``.
    params_file
        A YAML parameters file passed as ``--ros-args --params-file``.
    node_name
        Remap the node name (``-r __node:=...``); ``None`` keeps the node's own.
    arguments
        Extra command-line arguments placed before ``--ros-args``.
    ros_args
        Extra arguments appended after ``--ros-args``.
    domain_id
        ``ROS_DOMAIN_ID`` of the process and of the graph probe; ``None``
        takes the caller's ``ROS_DOMAIN_ID`` (0 if unset).
    log_path
        File receiving the process's stdout and stderr; a temporary file if
        ``None``.
    env
        Extra environment variables for the process.

    The process starts in its own session (so a Ctrl-C in the terminal does
    not reach it and :meth:`kill` can end its whole process group). Use it as
    a context manager, or call :meth:`start` and :meth:`close`.
    """

    def __init__(
        self,
        executable: str | os.PathLike,
        *,
        params: Mapping[str, object] | None = None,
        params_file: str | os.PathLike | None = None,
        node_name: str | None = None,
        arguments: Sequence[str] = (),
        ros_args: Sequence[str] = (),
        domain_id: int | None = None,
        log_path: str | os.PathLike | None = None,
        env: Mapping[str, str] | None = None,
    ) -> None:
        if domain_id is None:
            domain_id = int(os.environ.get('ROS_DOMAIN_ID', '0') or 0)
        if not 0 <= domain_id <= MAX_DOMAIN_ID:
            raise ValueError(f'domain_id must lie in [0, {MAX_DOMAIN_ID}], got {domain_id}')
        self.domain_id = domain_id
        self.executable = os.fspath(executable)
        self.command = [
            *arguments,
            *ros_arguments(params=params, params_file=params_file, node_name=node_name,
                           extra=ros_args),
        ]
        if log_path is None:
            handle, log_path = tempfile.mkstemp(prefix=f'{Path(self.executable).name}-',
                                                suffix='.log')
            os.close(handle)
        self.log_path = Path(log_path)
        self._extra_env = dict(env or {})
        self._process: subprocess.Popen | None = None
        self._log_file = None
        self._probe_context = None
        self._probe_node = None

    # -- lifetime ---------------------------------------------------------------

    def start(self) -> NodeProcess:
        """Start the process; returns ``self``. Raises if already started."""
        if self._process is not None:
            raise NodeProcessError(f'{self.executable!r} was already started')
        env = dict(os.environ)
        env.update({
            'ROS_DOMAIN_ID': str(self.domain_id),
            'PYTHONUNBUFFERED': '1',
            'RCUTILS_COLORIZED_OUTPUT': '0',
            'RCUTILS_LOGGING_BUFFERED_STREAM': '0',
        })
        env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
        env.setdefault('ROS_LOG_DIR', str(self.log_path.parent / 'ros_log'))
        env.update(self._extra_env)
        path = resolve_executable(self.executable, path=env.get('PATH'))
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        self._log_file = open(self.log_path, 'wb')  # noqa: SIM115 (closed in close())
        self._process = subprocess.Popen(
            [path, *self.command],
            stdin=subprocess.DEVNULL,
            stdout=self._log_file,
            stderr=subprocess.STDOUT,
            env=env,
            start_new_session=True,
        )
        return self

    def __enter__(self) -> NodeProcess:
        if self._process is None:
            self.start()
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    def close(self) -> None:
        """Stop the process if it still runs (SIGINT, then SIGKILL) and free the probe."""
        try:
            if self.running:
                try:
                    self.interrupt(timeout=DEFAULT_INTERRUPT_TIMEOUT)
                except NodeProcessError:
                    pass  # interrupt() already killed it
        finally:
            self._destroy_probe()
            if self._log_file is not None:
                self._log_file.close()
                self._log_file = None

    # -- state ------------------------------------------------------------------

    @property
    def pid(self) -> int:
        """Process id (raises if not started)."""
        return self._require_process().pid

    @property
    def running(self) -> bool:
        """True while the process has been started and has not exited."""
        return self._process is not None and self._process.poll() is None

    @property
    def returncode(self) -> int | None:
        """Exit code, ``None`` while running (negative: killed by that signal)."""
        return None if self._process is None else self._process.poll()

    def log(self) -> str:
        """Return everything the process wrote to stdout and stderr so far."""
        if self._log_file is not None:
            self._log_file.flush()
        try:
            return self.log_path.read_text(encoding='utf-8', errors='replace')
        except FileNotFoundError:
            return ''

    def wait_for_log(self, pattern: str, timeout: float) -> re.Match:
        """Wait until regex ``pattern`` is in the captured output; return its match.

        Raises
        ------
        NodeProcessError
            If the process exits first, or if ``timeout`` seconds pass; the
            message carries the captured output.
        """
        deadline = time.monotonic() + timeout
        while True:
            log = self.log()
            match = re.search(pattern, log)
            if match:
                return match
            if not self.running:
                raise NodeProcessError(f'{self.executable!r} exited ({self.returncode}) '
                                       f'before logging {pattern!r}', log=log)
            if time.monotonic() > deadline:
                raise NodeProcessError(f'{self.executable!r} logged no {pattern!r} within '
                                       f'{timeout} s', log=log)
            time.sleep(LOG_POLL_INTERVAL)

    # -- stopping ---------------------------------------------------------------

    def interrupt(self, timeout: float = DEFAULT_INTERRUPT_TIMEOUT) -> int:
        """Send SIGINT (as Ctrl-C does) and return the exit code.

        If the process has already exited, returns its exit code without
        sending anything.

        Raises
        ------
        NodeProcessError
            If it did not exit within ``timeout`` seconds; it is then killed
            and the message carries its captured output.
        """
        process = self._require_process()
        if process.poll() is not None:
            return process.returncode
        process.send_signal(signal.SIGINT)
        try:
            return process.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.kill()
            raise NodeProcessError(
                f'{self.executable!r} (pid {process.pid}) did not exit within {timeout} s '
                f'of SIGINT; killed it', log=self.log()) from None

    def kill(self) -> int | None:
        """SIGKILL the process group; returns the exit code (``None`` if not started)."""
        if self._process is None:
            return None
        if self._process.poll() is None:
            try:
                os.killpg(self._process.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        return self._process.wait()

    # -- the ROS graph ------------------------------------------------------------

    def wait_for_graph(
        self,
        node_name: str,
        *,
        namespace: str = '/',
        publishers: Iterable[str] = (),
        subscribers: Iterable[str] = (),
        services: Iterable[str] = (),
        timeout: float = DEFAULT_GRAPH_TIMEOUT,
    ) -> None:
        """Wait until node ``namespace/node_name`` is on the graph with these endpoints.

        Topic and service names without a leading ``/`` are taken relative
        to ``namespace``. A probe node on this process's domain looks at the
        graph every :data:`GRAPH_POLL_INTERVAL` seconds.

        Raises
        ------
        NodeProcessError
            If the process exits first, or if ``timeout`` seconds pass; the
            message says what was missing and carries the captured output.
        """
        from rclpy.node import NodeNameNonExistentError

        wanted = {
            'publishers': {_qualify(n, namespace) for n in publishers},
            'subscribers': {_qualify(n, namespace) for n in subscribers},
            'services': {_qualify(n, namespace) for n in services},
        }
        probe = self._probe()
        queries = {
            'publishers': probe.get_publisher_names_and_types_by_node,
            'subscribers': probe.get_subscriber_names_and_types_by_node,
            'services': probe.get_service_names_and_types_by_node,
        }
        deadline = time.monotonic() + timeout
        missing: dict[str, set[str]] = {'node': {f'{namespace.rstrip("/")}/{node_name}'}}
        while True:
            process = self._require_process()
            if process.poll() is not None:
                raise NodeProcessError(
                    f'{self.executable!r} exited with code {process.returncode} before '
                    f'{node_name!r} showed up on the graph', log=self.log())
            if (node_name, namespace) in probe.get_node_names_and_namespaces():
                missing = {}
                for kind, names in wanted.items():
                    try:
                        present = {name for name, _ in queries[kind](node_name, namespace)}
                    except NodeNameNonExistentError:
                        present = set()
                    if names - present:
                        missing[kind] = names - present
                if not missing:
                    return
            if time.monotonic() >= deadline:
                seen = sorted(f'{ns.rstrip("/")}/{n}'
                              for n, ns in probe.get_node_names_and_namespaces())
                raise NodeProcessError(
                    f'{node_name!r} not ready on ROS domain {self.domain_id} after {timeout} s: '
                    f'missing {_describe(missing)}; nodes seen: {seen}', log=self.log())
            time.sleep(GRAPH_POLL_INTERVAL)

    def _probe(self):
        if self._probe_node is None:
            import rclpy
            from rclpy.signals import SignalHandlerOptions

            context = rclpy.Context()
            rclpy.init(context=context, domain_id=self.domain_id,
                       signal_handler_options=SignalHandlerOptions.NO)
            self._probe_context = context
            self._probe_node = rclpy.create_node(
                f'graph_probe_{os.getpid()}_{id(self) & 0xFFFF:x}', context=context,
                start_parameter_services=False, enable_rosout=False)
        return self._probe_node

    def _destroy_probe(self) -> None:
        if self._probe_node is not None:
            self._probe_node.destroy_node()
            self._probe_node = None
        if self._probe_context is not None:
            self._probe_context.try_shutdown()
            self._probe_context = None

    def _require_process(self) -> subprocess.Popen:
        if self._process is None:
            raise NodeProcessError(f'{self.executable!r} has not been started')
        return self._process


def _describe(missing: Mapping[str, set[str]]) -> str:
    return '; '.join(f'{kind} {sorted(names)}' for kind, names in missing.items())
