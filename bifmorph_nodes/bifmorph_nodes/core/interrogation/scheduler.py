"""The sweep scheduler: locate the bifurcation boundary one ``b`` at a time, ROS-free.

A pure state machine fed one sensor sample at a time
(:meth:`SweepScheduler.on_sample`); it answers with typed events: gains to
send to the controller (:class:`GainsCommand`), phase changes, boundary
points and progress messages. Everything is driven by the sample times it
is given (never the wall clock), so a sweep is deterministic. The scheduler
node is a thin adapter that turns samples into calls and events into
messages; :func:`run_sweep` drives it against a
:class:`..loop.simulation.SampledLoopSimulation`.

Strategy ``'margin'`` (default), for each ``b``:

1. *approaching*: dwell-and-kick points from ``a_start`` towards the
   boundary; each kick's free response gives the two approaching modes
   (:func:`.onset.estimate_modes`) and the Zimmerman-Weissenburger flutter
   margin predicts the crossing (:func:`.onset.flutter_margin_prediction`);
   dwell points stay ``approach_margin`` short of the prediction.
2. *bisecting*: dwell-and-kick probes at the prediction, then regula falsi
   (Illinois) on the measured growth rate, safeguarded by bisection, each
   probe placed so that the next bracket is likely below the tolerance.
3. *confirming*: subcritical design (``beta < 0``): a probe just past the
   bracket must jump to the large limit cycle (:class:`.onset.JumpDetector`),
   whose amplitude is reported; otherwise the growth rate past the bracket
   is measured again and must still be positive.
4. *recovering*: the feedback is cut (or ``a`` moved past the fold of the
   subcritical branch) until ``|w|`` is back below ``rest_amplitude``.

Safeguards (issue 14; rules and tolerances in :mod:`.safeguards`): an
approach fit whose mode pair does not continue the previous one, or a
bisection probe whose least-damped mode is not one of the stable side's pair,
is measured again at the same ``a``; the prediction is trusted, and probes go,
at most ``trust_region`` of ``|a|`` past the last stable probe; a point needs
one mode on both ends of its bracket; when a rule keeps failing, or the
prediction is refuted, the sweep ramps from the last stable ``a`` in steps of
``fallback_step`` of ``|a|`` and says why (:class:`Progress`). A probe that
leaves ``|w|`` large is followed by a recovery to rest before the next.

Strategy ``'ramp'``: the paper's procedure -- fixed increments of ``a``, a
kick and a fixed wait at each, until the jump. Its onset lags the true one
(slow passage: just past the boundary the growth rate is tiny and the jump
takes longer than the wait); the bench measures by how much.

Safety in every phase: on the first sample with ``|w| >= amplitude_limit``
the feedback is cut (``GainsCommand(enabled=False)``) and the sweep aborts or
recovers and moves to the next ``b`` (``on_limit``).
"""
from __future__ import annotations

import math

from ..analysis.onset import JumpDetector
from ..validation import ParameterError, require_sorted_finite
from .approach import ApproachMixin
from .bisection import BisectionMixin
from .config import SweepConfig
from .confirmation import ConfirmationMixin
from .events import (
    Event,
    MeasuredBoundaryPoint,
    PhaseChange,
    Progress,
    StatusMixin,
    SweepStatus,
)
from .probing import Dwell, Probe, ProbingMixin
from .recovery import RecoveryMixin

# -- events ------------------------------------------------------------------------------


class SweepScheduler(StatusMixin, ProbingMixin, ApproachMixin, BisectionMixin, ConfirmationMixin,
                     RecoveryMixin):
    """The sweep state machine (see the module notes).

    Parameters
    ----------
    config : SweepConfig

    Call :meth:`start`, then :meth:`on_sample` for every sensor sample; act
    on the returned events in order.
    """

    def __init__(self, config: SweepConfig):
        if not isinstance(config, SweepConfig):
            raise ParameterError(f"config must be a SweepConfig, got {type(config).__name__}")
        self.config = config
        self.reset()

    # -- control -------------------------------------------------------------------

    def reset(self) -> None:
        """Back to ``idle``, forgetting the points found."""
        self.phase = "idle"
        self.points: list[MeasuredBoundaryPoint] = []
        self._queue: list[float] = []
        self._b: float | None = None
        self._a: float | None = None
        self._time: float | None = None
        self._period: float | None = None
        self._b_start: float | None = None
        self._dwell: Dwell | None = None
        self._probes: list[Probe] = []
        self._lower: Probe | None = None
        self._upper: Probe | None = None
        self._kept_side = 0
        self._refining = False  # probing a closed noisy bracket's zero: its ends stay
        self._dropped_upper: Probe | None = None  # an approach probe's growth, measured again
        self._predicted: float | None = None
        self._measured = 0  # dwell probes of this b, rejected fits included
        self._suspect: Probe | None = None  # the last rejected fit, to be outvoted
        self._remeasured = 0
        self._fallback: str | None = None  # why the sweep ramps, once it does
        self._detector: JumpDetector | None = None
        self._jump_time: float | None = None
        self._onset: float | None = None
        self._onset_error = 0.0
        self._last_step: int | None = None
        self._recovery_start: float | None = None
        self._confirm_start: float | None = None
        self._after_rest: tuple[float, str] | None = None  # the dwell and phase to resume
        self._needs_rest = False
        self._noise: tuple[float, float] | None = None  # white noise on (w, w'), once noisy
        self._kick_scale = 1.0  # of config.kick_force, for the probes
        self._long_dwell = False  # bisection probes of NOISY_DWELL, once noisy
        self._rest_block = 1
        self._enabled = False
        self._rest_peak = 0.0
        self._rest_count = 0
        self._rest_peaks = []
        self._ramp_level = 0

    def start(self, b_values=None) -> list[Event]:
        """Begin a sweep over ``b_values`` (default: the config's).

        Returns the first events (the first gains). Points found by earlier
        sweeps stay in :attr:`points`; :meth:`reset` clears them.
        """
        values = self.config.b_values if b_values is None else \
            require_sorted_finite("b_values", b_values)
        points = self.points
        self.reset()
        self.points = points
        self._queue = list(values)
        return self._next_b([])

    def stop(self) -> list[Event]:
        """Abort the sweep now: cut the feedback."""
        if self.phase in ("done", "aborted", "idle"):
            return []
        events = [self._cut()]
        self._enter("aborted", "stopped on request", events)
        return events

    def restart_current(self) -> list[Event]:
        """Measure the current ``b`` again from the start, e.g. after a plant fault.

        The feedback is cut and the plant brought to rest first, exactly as
        between two ``b`` values; the probes of the interrupted ``b`` are dropped.
        """
        if self.phase in ("idle", "done", "aborted") or self._b is None:
            return []
        self._queue.insert(0, self._b)
        self._dwell = None
        events: list[Event] = [self._cut()]
        self._enter("recovering", f"b={self._b:g}: restarting after a plant fault", events)
        self._reset_rest()
        return events

    def status(self) -> SweepStatus:
        """Phase, gains, bracket, prediction and the last measurement."""
        last = self._probes[-1] if self._probes else None
        return self._status(
            predicted_a=self._predicted,
            frequencies=tuple(m.frequency for m in last.pair) if last else (),
            probes=self._measured if self.config.strategy == "margin" else self._ramp_level)

    # -- the sample callback -------------------------------------------------------------

    def on_sample(self, step: int, sim_time: float, displacement: float,
                  slope: float) -> list[Event]:
        """Feed one sensor sample; returns the events it causes (often none).

        Parameters
        ----------
        step : int
            Sample index; a sample not newer than the last one is ignored
            (duplicated or out of order over the transport).
        sim_time : float
            Its simulated time: every duration of the sweep is measured on it.
        displacement, slope : float
            The two sensor outputs ``w(x_s)``, ``w'(x_s)``.
        """
        if self.phase in ("idle", "done", "aborted"):
            return []
        if self._last_step is not None and step <= self._last_step:
            return []
        self._last_step = step
        if self._time is not None and self._period is None and sim_time > self._time:
            self._period = sim_time - self._time
        self._time = sim_time
        if self._b_start is None:
            self._b_start = sim_time
        events: list[Event] = []
        if not (math.isfinite(displacement) and math.isfinite(slope)) or \
                abs(displacement) >= self.config.amplitude_limit:
            self._on_limit(displacement, events)
            return events
        if self.phase == "recovering":
            self._recover(displacement, events)
        elif self.phase == "confirming" and self.config.subcritical:
            self._confirm_jump(displacement, events)
        elif self.config.strategy == "ramp":
            self._ramp(displacement, events)
        else:
            dwell = self._record(sim_time, displacement, slope)
            if dwell is not None:
                self._on_probe(dwell, events)
        return events

    # -- dwell bookkeeping -----------------------------------------------------------------


    # -- margin strategy -------------------------------------------------------------------


    def _give_up(self, reason: str, events: list[Event]) -> None:
        events.append(Progress(f"b={self._b:g}: no boundary point ({reason})"))
        self._start_recovery(events)

    # -- ramp strategy -------------------------------------------------------------------------


    # -- recovery and the next b ---------------------------------------------------------------


    def _next_b(self, events: list[Event]) -> list[Event]:
        c = self.config
        if not self._queue:
            self._enter("done", f"sweep finished: {len(self.points)} boundary points", events)
            return events
        self._b = self._queue.pop(0)
        self._b_start = self._time
        self._probes = []
        self._lower = self._upper = None
        self._kept_side, self._refining, self._dropped_upper = 0, False, None
        self._predicted = self._onset = None
        self._onset_error = 0.0  # standard error of a noisy point's regression zero
        self._measured, self._suspect, self._remeasured, self._fallback = 0, None, 0, None
        self._needs_rest = False
        self._ramp_level = 0
        self._enter("approaching", f"b={self._b:g}: approaching from a={c.a_start:.6g} "
                    f"({c.strategy})", events)
        if c.strategy == "ramp":
            self._detector = None  # built on the first sample, once the period is known
            self._ramp_level = 1
            self._begin_dwell(c.a_start, c.ramp_dwell, events)
        else:
            self._begin_dwell(c.a_start, c.dwell, events)
        return events

    # -- safety ----------------------------------------------------------------------------------


    def _enter(self, phase: str, message: str, events: list[Event]) -> None:
        if phase == "bisecting":
            self._kept_side = 0
        self.phase = phase
        events.append(PhaseChange(phase, message))


