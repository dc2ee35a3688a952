"""Predicted boundaries for the views, computed in a child process so the monitor keeps up."""
from __future__ import annotations

import math
import multiprocessing
import os
import signal
from collections.abc import Callable
from dataclasses import dataclass, field

from .entities import is_finite_number


@dataclass(frozen=True)
class BoundaryRequest:
    """A Hopf boundary to compute: panel parameters, loop, b range, optional one damage.

    Parameters
    ----------
    panel : dict
        ``PanelParameters`` keyword arguments (without damage).
    control_period : float
        Sampling period h of the loop (0: the continuous loop).
    b_range : (float, float)
        Range of b to follow the boundary over.
    damage_location, damage_level : float
        One section of damage (the paper's 1.25 % at m = 80); NaN: healthy.
    label : str
        Shown with the result.
    sim_time : float
        Time to draw the result at (damaged fits follow the estimate).
    """

    panel: dict = field(default_factory=dict)
    control_period: float = 0.0005
    b_range: tuple[float, float] = (-10.0, 10.0)
    damage_location: float = math.nan
    damage_level: float = math.nan
    label: str = "healthy (predicted)"
    sim_time: float = 0.0


def compute_boundary(request: BoundaryRequest) -> list[tuple[float, float]]:
    """The Hopf boundary ``[(a, b), ...]`` for the request, from the core (slow: seconds+)."""
    from ..core.analysis.continuation import continue_boundary
    from ..core.analysis.stability import ContinuousLoop, SampledLoop
    from ..core.models.panel import PanelModel, PanelParameters, section_damage

    params = PanelParameters(**request.panel)
    if is_finite_number(request.damage_location):
        params = params.with_damage(section_damage(request.damage_location,
                                                   request.damage_level, params.sections))
    loop = (SampledLoop(request.control_period) if request.control_period > 0
            else ContinuousLoop())
    points = continue_boundary(PanelModel(params), loop, b_range=tuple(request.b_range),
                               kind="hopf")
    return [(float(p.a), float(p.b)) for p in points]


def _boundary_worker(connection, request: BoundaryRequest) -> None:
    """Child process: lowest CPU priority, deaf to Ctrl-C (the parent stops it)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    os.nice(19)
    try:
        connection.send(("ok", compute_boundary(request)))
    except Exception as error:  # noqa: BLE001 - reported to the parent, never raised there
        connection.send(("error", f"{type(error).__name__}: {error}"))
    finally:
        connection.close()


class BoundaryJobs:
    """Computes boundaries one at a time in a niced child process; latest request wins.

    The continuation takes tens of CPU seconds at m = 80 (measured: ~70 s for
    b in [-20, 20]); in a child at nice 19 it neither holds the monitor's GIL
    nor takes CPU from the closed loop. :meth:`poll` (call it from a timer)
    returns finished results without blocking.

    Parameters
    ----------
    compute : callable, optional
        Replaces the child process with a synchronous ``compute(request)``
        (tests); exceptions are returned as errors like the child's.
    """

    def __init__(self, compute: Callable[[BoundaryRequest], list] | None = None):
        self._compute = compute
        self._context = multiprocessing.get_context("spawn")
        self._running: tuple | None = None  # (process, connection, request)
        self._pending: BoundaryRequest | None = None
        self._done: list[tuple[BoundaryRequest, str, object]] = []

    def submit(self, request: BoundaryRequest) -> None:
        """Queue a request (replaces a queued one that has not started)."""
        if self._compute is not None:
            try:
                self._done.append((request, "ok", self._compute(request)))
            except Exception as error:  # noqa: BLE001 - same contract as the child
                self._done.append((request, "error", f"{type(error).__name__}: {error}"))
            return
        self._pending = request
        self._start_next()

    def _start_next(self) -> None:
        if self._running is not None or self._pending is None:
            return
        request, self._pending = self._pending, None
        receiver, sender = self._context.Pipe(duplex=False)
        process = self._context.Process(target=_boundary_worker, args=(sender, request),
                                        name="bifmorph-boundary", daemon=True)
        process.start()
        sender.close()
        self._running = (process, receiver, request)

    @property
    def busy(self) -> bool:
        return self._running is not None or self._pending is not None

    def poll(self) -> list[tuple[BoundaryRequest, str, object]]:
        """Finished ``(request, 'ok' | 'error', points | message)`` since the last poll."""
        if self._running is not None:
            process, receiver, request = self._running
            result = None
            if receiver.poll():
                try:
                    result = receiver.recv()
                except EOFError:
                    result = ("error", f"boundary process exited with code {process.exitcode}")
            elif not process.is_alive():
                result = ("error", f"boundary process exited with code {process.exitcode}")
            if result is not None:
                receiver.close()
                process.join(timeout=1.0)
                self._running = None
                self._done.append((request, *result))
                self._start_next()
        done, self._done = self._done, []
        return done

    def close(self) -> None:
        """Stop a running computation and forget queued ones."""
        self._pending = None
        if self._running is not None:
            process, receiver, _ = self._running
            process.terminate()
            process.join(timeout=2.0)
            receiver.close()
            self._running = None
