"""The ``main`` every node shares: init, spin, clean shutdown.

Follows demo_nodes_py: ``KeyboardInterrupt`` and ``ExternalShutdownException``
end the spin quietly, ``finally`` destroys the node and shuts rclpy down, so
Ctrl-C (SIGINT) and SIGTERM both finish files and release DDS resources. An
invalid start-up parameter ends the process with exit code 2 and one line.
"""
from __future__ import annotations

import os
import signal
import sys

import rclpy
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.signals import SignalHandlerOptions

from .core.validation import ParameterError

#: Longest wait inside one spin: with rclpy's own signal handlers off, a
#: signal is handled by Python when the wait returns, so this bounds how long
#: Ctrl-C or SIGTERM takes to be noticed.
SIGNAL_POLL = 0.1
#: ``BIFMORPH_EXECUTOR=single`` selects rclpy's SingleThreadedExecutor. The default
#: is rclpy's (experimental in Jazzy) EventsExecutor: measured here, it runs the
#: lockstep plant-controller loop 2-3.5x faster (e.g. 954-1609 vs 462-472 steps/s).
#: A node class with ``events_executor = False`` always gets the SingleThreadedExecutor
#: (the recorder and the monitor take messages from their subscriptions themselves,
#: which the EventsExecutor does not support: "null argument to internal routine").
EXECUTOR_ENV = "BIFMORPH_EXECUTOR"


_interrupted = False


def _on_signal(signum, frame):
    global _interrupted
    _interrupted = True
    raise KeyboardInterrupt


def run_node(node_class, args=None) -> int:
    """Create ``node_class()``, spin it until shutdown, return the exit code."""
    # rclpy's own handlers would shut the context down before destroy_node could
    # log or publish its last words; a plain KeyboardInterrupt keeps it valid
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, _on_signal)
    signal.signal(signal.SIGTERM, _on_signal)  # SIGTERM ends the spin like Ctrl-C
    node = None
    code = 0
    try:
        node = node_class()
        single = os.environ.get(EXECUTOR_ENV) == "single" or \
            not getattr(node_class, "events_executor", True)
        executor = SingleThreadedExecutor() if single else EventsExecutor()
        executor.add_node(node)
        while rclpy.ok():
            executor.spin_once(timeout_sec=SIGNAL_POLL)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:
        # a signal landing inside rclpy's message conversion surfaces as a generic
        # RuntimeError; after a signal it is the interrupt, otherwise a real error
        if not _interrupted:
            raise
    except (ParameterError, InvalidParameterValueException,
            InvalidParameterTypeException) as error:
        print(f"{node_class.__name__}: invalid parameter: {error}", file=sys.stderr)
        code = 2
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code
