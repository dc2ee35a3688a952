"""The limit cycle just past a boundary point: amplitude, frequency and phase portrait.

The post-bifurcation features of the paper (Section 4.2, Figs. 15 and 16):
past a Hopf point the nonlinear design holds the panel on a limit cycle whose
amplitude and frequency are measured at the sensor. :func:`cycle_past` places
the gain ``offset`` of ``|a_c|`` past the point (where the sweep confirms a
point and reads its amplitude: ``SweepConfig.confirm_offset``), kicks the
panel at rest in its first mode, simulates the point's own loop until the
cycle settles and measures it:

- continuous loop: :class:`.integrator.ClosedLoopIntegrator` (the force
  evaluated implicitly at both ends of each step, the paper's loop);
- sampled loop (zero latency, the integrator hold): the plant node's stepper
  :class:`.integrator.HeldForceIntegrator` with the law's force computed
  from each sample and held over the period, as the controller node answers
  (:class:`.simulation.SampledLoopSimulation` runs the same loop through the
  controller's per-sample logic, ~50x slower).

The amplitude is ``max |w(x_s)|`` over a window, refined between samples by a
parabola through the largest sample and its neighbours (sampling alone
misses the peak by up to ``(omega dt)^2 / 8``, 5e-4 at the continuous step);
the frequency comes from the upward zero crossings of the window. Also
recorded: what the sweep's confirmation rule would have read during the
transient (three consecutive one-period peaks within 2 %, after the jump
passed ``SweepConfig.jump_amplitude``), the measured side of the features'
noise.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..loop.feedback import FeedbackLaw
from ..validation import ConvergenceError, ParameterError, require_positive, require_range
from .boundary import BoundaryPoint
from .criticality import DEFAULT_LAW, SIMULATION_STEP, kicked_state
from .criticality import _zero_crossing_frequency as zero_crossing_frequency
from .stability import ContinuousLoop, require_plant

#: Where the cycle is measured past the point, as a fraction of ``|a_c|``: the
#: sweep's confirmation probe (``SweepConfig.confirm_offset``).
CYCLE_OFFSET = 0.01
#: First-mode kick that starts the jump (y1 = 0.005: past the unstable cycle
#: 0.0176 sqrt(|a - a_c|) of the default design, criticality.DEFAULT_BETA, which
#: is 0 past the point; measured: the jump lands on the cycle after ~7 time units).
CYCLE_KICK = 0.005
#: Onset periods per measurement window (2 time units for the flutter mode).
CYCLE_WINDOW_PERIODS = 10
#: Settled: the window peak changed by less than this fraction over two windows.
#: Measured (m = 80, b = 0, sampled h = 0.0005): after the jump the peak decays
#: onto the cycle by a factor ~2.5 per window and is constant to 1e-5 from about
#: 24 time units on; a 10 % damage at x = 1/4 moves it by 3e-3.
CYCLE_SETTLE_TOLERANCE = 1e-4
#: Longest simulation (time units).
CYCLE_MAX_TIME = 150.0
#: The sweep's confirmation rule: the jump counts from ``SweepConfig.jump_amplitude``
#: on, and its amplitude is read once three consecutive one-period peaks agree to
#: 2 % (``confirmation.ConfirmationMixin._confirm_jump``).
SWEEP_JUMP_AMPLITUDE = 0.02
SWEEP_SETTLE_FRACTION = 0.02
#: No cycle: the peak fell below this fraction of the kick, or exceeded this size.
DECAYED_FRACTION = 0.05
DIVERGED_AMPLITUDE = 2.0


@dataclass(frozen=True, eq=False)
class LimitCycle:
    """The settled limit cycle past a boundary point, measured at the sensor.

    Attributes
    ----------
    point : BoundaryPoint
        The onset the cycle is past.
    a : float
        The gain simulated, ``point.a * (1 + offset)``.
    amplitude : float
        ``max |w(x_s)|`` over the last window.
    frequency : float
        Frequency of the cycle (rad per time unit, zero crossings of the last window).
    settled : bool
        Whether the window peaks settled within the simulated time.
    time : float
        Simulated time.
    sweep_reading : float
        The amplitude the sweep's confirmation rule reads during the
        transient (NaN if it never fires): its difference from ``amplitude``
        is the reading error of a sweep point.
    displacement, velocity : ndarray
        ``w(x_s)`` and ``dw/dtau(x_s)`` over one more period of the cycle
        (its own frequency's, to the nearest sample: a closed loop, Fig. 16).
    history : tuple of float
        The peak of every window.
    """

    point: BoundaryPoint
    a: float
    amplitude: float
    frequency: float
    settled: bool
    time: float
    sweep_reading: float
    displacement: np.ndarray
    velocity: np.ndarray
    history: tuple[float, ...]

    @property
    def onset_frequency(self) -> float:
        """Frequency of the critical eigenvalue at the onset (what the sweep publishes)."""
        return self.point.frequency


class _Stepper:
    """One sample of the point's loop at a time: ``advance()``, then ``w``, ``v`` at the sensor."""

    def __init__(self, plant, law: FeedbackLaw, loop, state):
        from ..loop.integrator import ClosedLoopIntegrator, HeldForceIntegrator

        self.sensor = plant.output_matrix[0]
        self.dof = plant.dof
        if isinstance(loop, ContinuousLoop):
            self.dt, self._law = SIMULATION_STEP, None
            self._solver = ClosedLoopIntegrator(plant, law, SIMULATION_STEP, state)
            self._steps = 1
        else:
            if loop.latency != 0:
                raise ParameterError(f"the point's loop must have latency 0, got {loop.latency}")
            self.dt, self._law, self._steps = loop.period, law, loop.substeps
            self._solver = HeldForceIntegrator(plant, loop.period / loop.substeps, state)

    def advance(self) -> float:
        """One period (the force of the current sample held); returns ``w(x_s)`` after it."""
        if self._law is not None:
            self._solver.set_force(self._law.force(*self._solver.outputs())[0])
        message = self._solver.advance(self._steps)
        if message is not None:
            raise ConvergenceError(f"the loop's integrator failed: {message}")
        return self._solver.outputs()[0]

    def velocity(self) -> float:
        return float(self.sensor @ self._solver.y[self.dof:])


def refined_peak(samples: np.ndarray) -> float:
    """``max |x|`` of a sampled oscillation, refined by a parabola through the top three samples."""
    magnitude = np.abs(samples)
    k = int(np.argmax(magnitude))
    if 0 < k < len(samples) - 1:
        left, top, right = magnitude[k - 1:k + 2]
        curvature = left - 2.0 * top + right
        if curvature < 0:
            return float(top - 0.125 * (right - left) ** 2 / curvature)
    return float(magnitude[k])


def sweep_reading(samples: np.ndarray, block: int, *, jump_amplitude: float = SWEEP_JUMP_AMPLITUDE,
                  settle_fraction: float = SWEEP_SETTLE_FRACTION) -> float:
    """The amplitude the sweep's confirmation reads from a record of ``w(x_s)`` (NaN: none).

    Peaks of consecutive ``block``-sample blocks from the first sample past
    ``jump_amplitude`` on; the reading is the last of the first three peaks
    that agree to ``settle_fraction`` of it.
    """
    past = np.flatnonzero(np.abs(samples) >= jump_amplitude)
    if past.size == 0:
        return math.nan
    tail = samples[past[0]:]
    peaks = np.abs(tail[:len(tail) // block * block]).reshape(-1, block).max(axis=1)
    for k in range(2, len(peaks)):
        if (abs(peaks[k] - peaks[k - 1]) <= settle_fraction * peaks[k]
                and abs(peaks[k - 1] - peaks[k - 2]) <= settle_fraction * peaks[k]):
            return float(peaks[k])
    return math.nan


def cycle_past(plant, point: BoundaryPoint, law: FeedbackLaw = DEFAULT_LAW, *,
               offset: float = CYCLE_OFFSET, kick: float = CYCLE_KICK,
               settle_tolerance: float = CYCLE_SETTLE_TOLERANCE,
               max_time: float = CYCLE_MAX_TIME) -> LimitCycle:
    """Simulate the point's loop ``offset`` past a Hopf point and measure the settled cycle.

    Parameters
    ----------
    plant : SecondOrderPlant
        The structure (a :class:`.panel.PanelModel`: kicked in its first mode).
    point : BoundaryPoint
        A Hopf point on a continuous loop or a zero-latency sampled loop.
    law : FeedbackLaw
        The nonlinear design (cubic, quintic, saturation); its ``a``, ``b``
        are replaced by ``point.a * (1 + offset)`` and ``point.b``.
    offset : float
        Fraction of ``|a_c|`` past the point, in (0, 1).
    kick : float
        First-mode displacement ``y1`` at the start (> 0).
    settle_tolerance, max_time : float
        Settling criterion of the window peaks and the longest run.

    Returns
    -------
    LimitCycle

    Raises
    ------
    ParameterError
        For bad arguments.
    ConvergenceError
        If the loop decays to rest or diverges instead of settling on a cycle
        (a ``settled=False`` cycle is returned when it only runs out of time).
    """
    require_plant(plant)
    if not isinstance(point, BoundaryPoint) or point.kind != "hopf":
        raise ParameterError(f"point must be a Hopf BoundaryPoint, got {point!r}")
    if not isinstance(law, FeedbackLaw):
        raise ParameterError(f"law must be a FeedbackLaw, got {law!r}")
    offset = require_range("offset", offset, 0.0, 1.0, low_open=True, high_open=True)
    kick = require_positive("kick", kick)
    settle_tolerance = require_positive("settle_tolerance", settle_tolerance)
    max_time = require_positive("max_time", max_time)
    a = point.a * (1.0 + offset)
    stepper = _Stepper(plant, law.with_gains(a=a, b=point.b), point.loop,
                       kicked_state(plant, kick))
    period_samples = max(3, int(round(2 * math.pi / point.frequency / stepper.dt)))
    window = CYCLE_WINDOW_PERIODS * period_samples
    max_windows = max(3, int(max_time / (window * stepper.dt)))
    record = np.empty(max_windows * window)
    history: list[float] = []
    settled = False
    for index in range(max_windows):
        chunk = record[index * window:(index + 1) * window]
        for k in range(window):
            chunk[k] = stepper.advance()
        peak = refined_peak(chunk)
        history.append(peak)
        if not math.isfinite(peak) or peak > DIVERGED_AMPLITUDE:
            raise ConvergenceError(f"the loop diverged at a = {a:.6g}, b = {point.b:g} "
                                   f"(|w| = {peak:.3g})")
        if peak < DECAYED_FRACTION * kick:
            raise ConvergenceError(f"no limit cycle at a = {a:.6g}, b = {point.b:g}: the loop "
                                   f"decayed to rest from a kick of {kick:g}")
        if len(history) >= 3 and all(abs(history[-j] - history[-j - 1]) <= settle_tolerance * peak
                                     for j in (1, 2)):
            settled = True
            break
    record = record[:len(history) * window]
    frequency = zero_crossing_frequency(record[-window:], stepper.dt)
    # one more period of the cycle's own (a closed portrait), with the velocity at the sensor
    cycle_samples = (int(round(2 * math.pi / frequency / stepper.dt)) if frequency > 0
                     else period_samples)
    portrait = np.empty((cycle_samples + 1, 2))
    for k in range(cycle_samples + 1):
        portrait[k] = stepper.advance(), stepper.velocity()
    return LimitCycle(point, a, history[-1], frequency, settled, len(record) * stepper.dt,
                      sweep_reading(record, period_samples), portrait[:, 0], portrait[:, 1],
                      tuple(history))
