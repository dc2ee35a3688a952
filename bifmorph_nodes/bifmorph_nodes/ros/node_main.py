"""The ``main`` every node shares: init, spin, clean shutdown.

Follows demo_nodes_py (``finally`` destroys the node and shuts rclpy down,
so Ctrl-C and SIGTERM both finish files and release DDS resources), with
one difference: SIGINT and SIGTERM only ask the spin loop to stop. Raising
``KeyboardInterrupt`` from the handler, as Python's default one does, lands
in whatever callback is running: rclpy's EventsExecutor then logs "[FATAL]
Exception in 'timers' callback: KeyboardInterrupt" with a traceback, and a
second Ctrl-C inside pybind11 aborted the process (exit -6) or cut
``destroy_node`` short (the recorder finishing its file). Once stopping,
further Ctrl-C are ignored, and the node waits (:func:`wait_for_readers`)
until its readers have what it published before its publishers go. Stopping
takes at most one callback, :data:`SIGNAL_POLL` and :data:`ACKNOWLEDGE_TIMEOUT`;
exit code 0. An invalid start-up parameter ends the process with exit code 2
and one line. Before ``rclpy.init``, Fast DDS is pointed at the package's
profile file (:func:`use_package_transport_profile`).

A console script ends with :func:`exit_after`: once the node is destroyed and
rclpy shut down (files finished, logging flushed), the atexit handlers run and
the process exits without the interpreter's teardown of its C extensions
(rclpy, Fast DDS, numba), which took 2-4 s after the last Python line on this
2-core machine under load (0.1-0.2 s without it), beyond the 2 s a node has to
exit and launch's 5 s before SIGTERM.
"""
from __future__ import annotations

import atexit
import os
import signal
import sys
import threading
import time
from typing import NoReturn

import rclpy
from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
from rclpy.duration import Duration
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.signals import SignalHandlerOptions

from ..core.validation import ParameterError

#: Longest wait inside one spin: with rclpy's own signal handlers off, a
#: signal is handled by Python when the wait returns, so this bounds how long
#: Ctrl-C or SIGTERM takes to be noticed (after the callback that is running).
SIGNAL_POLL = 0.1
#: ``BIFMORPH_EXECUTOR=single`` selects rclpy's SingleThreadedExecutor. The default
#: is rclpy's (experimental in Jazzy) EventsExecutor: measured here, it runs the
#: lockstep plant-controller loop 2-3.5x faster (e.g. 954-1609 vs 462-472 steps/s).
#: A node class with ``events_executor = False`` always gets the SingleThreadedExecutor
#: (the recorder and the monitor take messages from their subscriptions themselves,
#: which the EventsExecutor does not support: "null argument to internal routine").
EXECUTOR_ENV = "BIFMORPH_EXECUTOR"
#: Wall seconds a stopping node waits, in all, for its readers to acknowledge
#: what it published: a reliable writer resends what a reader missed only while
#: it exists, so a recorder that lags behind (a loaded machine) would otherwise
#: lose the run's last seconds, unseen. A reader that does not catch up in time
#: is named in a warning; the bound keeps Ctrl-C quick and within launch's 5 s.
ACKNOWLEDGE_TIMEOUT = 1.0
#: The environment variables through which Fast DDS 2 (Jazzy) and 3 load an XML profile file.
PROFILES_FILE_ENV = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
#: The package's Fast DDS profile file (why: its comments), under share/bifmorph_nodes.
PROFILES_FILE = "config/fastdds.xml"


def use_package_transport_profile() -> None:
    """Have Fast DDS load the package's profile file, unless the user named one."""
    if any(os.environ.get(name) for name in PROFILES_FILE_ENV):
        return
    try:
        path = os.path.join(get_package_share_directory("bifmorph_nodes"), PROFILES_FILE)
    except PackageNotFoundError:  # run from a source tree: Fast DDS's defaults
        return
    if os.path.isfile(path):
        os.environ[PROFILES_FILE_ENV[0]] = path


def wait_for_readers(node, timeout: float = ACKNOWLEDGE_TIMEOUT) -> bool:
    """Wait until every reader has acknowledged what ``node`` published.

    Returns whether all did within ``timeout`` wall seconds; a warning names
    each topic where some reader did not.
    """
    deadline = time.monotonic() + timeout
    acknowledged = True
    for publisher in node.publishers:
        left = max(deadline - time.monotonic(), 0.0)
        if not publisher.wait_for_all_acked(Duration(seconds=left)):
            acknowledged = False
            node.get_logger().warning(
                f"{publisher.topic_name}: a reader had not acknowledged every message "
                f"{timeout:g} s after the stop; it may miss the last ones")
    return acknowledged


def run_node(node_class, args=None) -> int:
    """Create ``node_class()``, spin it until shutdown, return the exit code."""
    use_package_transport_profile()
    # rclpy's own handlers would shut the context down before destroy_node could
    # log or publish its last words; a flag keeps it valid
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop_requested = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):  # SIGTERM ends the spin like Ctrl-C
        signal.signal(signum, lambda signum, frame: stop_requested.set())
    node = None
    code = 0
    try:
        node = node_class()
        single = os.environ.get(EXECUTOR_ENV) == "single" or \
            not getattr(node_class, "events_executor", True)
        executor = SingleThreadedExecutor() if single else EventsExecutor()
        executor.add_node(node)
        while rclpy.ok() and not stop_requested.is_set():
            executor.spin_once(timeout_sec=SIGNAL_POLL)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass  # a node's own KeyboardInterrupt (the monitor's guards), or rclpy shut down
    except (ParameterError, InvalidParameterValueException,
            InvalidParameterTypeException) as error:
        print(f"{node_class.__name__}: invalid parameter: {error}", file=sys.stderr)
        code = 2
    finally:
        # a repeated Ctrl-C changes nothing now; ignored (not just flagged) because
        # Python's finalization puts SIGINT back to its default, which kills the
        # process with -2; SIGTERM still kills after shutdown, as an escalation should
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        if node is not None:
            if rclpy.ok():
                wait_for_readers(node)
            node.destroy_node()
        rclpy.try_shutdown()
    return code


def exit_after(node_class, args=None) -> NoReturn:
    """Run ``node_class`` (:func:`run_node`) and end the process with its exit code."""
    code = run_node(node_class, args)
    atexit._run_exitfuncs()  # what interpreter exit would run first (e.g. Rerun's flush)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
