"""Dwell-and-kick probes: one ``a`` held, a kick, the free response measured."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..analysis.fed_back_noise import fed_back_noise_growth_error, white_noise_level
from ..analysis.onset import BOOTSTRAP_REPLICATES, ModeEstimate, estimate_modes
from .config import (
    GROWTH_RATE_ERROR_FLOOR,
    NOISY_DWELL,
    NOISY_DWELL_PERIOD,
    NOISY_KICK_PEAK,
    NOISY_KICK_SCALE,
    NOISY_LONG_DWELL_RATIO,
    NOISY_RATIO,
    NOISY_REFINEMENT_PROBES,
    NOISY_TOLERANCE_SCALE,
    PROBE_RESIDUE_FRACTION,
    RESIDUE_FRACTION,
    SATURATION_FRACTION,
    UNRESOLVED_FIT_RATIO,
)
from .events import Event, GainsCommand, Progress


@dataclass
class Probe:
    a: float
    growth_rate: float
    error: float
    frequency: float
    pair: tuple[ModeEstimate, ...]
    peak: float
    residue: float = 0.0  # peak |w| over the window's last RESIDUE_FRACTION
    mean_square: float = 0.0  # of the response w over the window, sensor noise removed
    kicked: float = 0.0  # amplitude of w over the window's first RESIDUE_FRACTION, noise removed
    fit_error: float = 0.0  # the critical mode's own (bootstrap) growth-rate scatter
    noise_error: float = GROWTH_RATE_ERROR_FLOOR  # the part of ``error`` the noise explains
    bootstrapped: bool = True  # ``error`` holds the fit's bootstrap scatter (not the approach's)

    @property
    def resolved(self) -> bool:
        """False if the fit scatters far beyond the noise (:data:`.config.UNRESOLVED_FIT_RATIO`)."""
        return self.fit_error <= UNRESOLVED_FIT_RATIO * self.noise_error

    def effective_gain(self, beta: float, gamma: float) -> float:
        """The linear gain the cubic and quintic terms make of ``a`` at this response.

        Describing function of ``beta w^3 - gamma w^5`` for ``w = A sin``:
        ``(3/4) beta A^2 - (5/8) gamma A^4``, with ``A^2 = 2 mean(w^2)``.
        """
        amplitude2 = 2.0 * self.mean_square
        return self.a + 0.75 * beta * amplitude2 - 0.625 * gamma * amplitude2 ** 2


@dataclass
class Dwell:
    """One dwell: gains sent at ``start``; the window after ``settle`` is recorded."""

    a: float
    duration: float
    start: float | None = None
    kick_scale: float = 1.0  # of config.kick_force
    times: list = field(default_factory=list)
    w: list = field(default_factory=list)
    slope: list = field(default_factory=list)


def response_amplitude(samples: np.ndarray, noise_std: float) -> float:
    """Amplitude of the sine whose mean square is that of ``samples`` less the noise's.

    Never below a tenth of the samples' RMS x sqrt(2), so a record drowned in
    noise keeps a positive amplitude.
    """
    mean_square = float(np.mean(samples ** 2))
    return math.sqrt(2.0 * max(mean_square - noise_std ** 2, mean_square / 100.0))


def normal_cdf(z: float) -> float:
    return 0.5 * math.erfc(-z / math.sqrt(2.0))


class ProbingMixin:
    """Dwell at one ``a``, kick, record the response, fit its modes (every phase probes so).

    Under sensor noise (a record's white noise above :data:`.config.NOISY_RATIO`
    of its peak) the sweep turns noisy for the rest of the run: larger kicks
    (:data:`.config.NOISY_KICK_PEAK`), longer bisection dwells
    (:data:`.config.NOISY_DWELL`, in proportion to the period above
    :data:`.config.NOISY_DWELL_PERIOD`, up to :data:`.config.NOISY_LONG_DWELL_RATIO`),
    a growth-rate error that includes the noise
    the loop feeds back (:mod:`..analysis.fed_back_noise`) and a bracket of
    :data:`.config.NOISY_TOLERANCE_SCALE` tolerances.
    """

    def _command(self, a: float, *, kick: bool = True, kick_scale: float = 1.0) -> GainsCommand:
        self._a = a
        self._enabled = True
        c = self.config
        return GainsCommand(a, self._b, c.beta, c.gamma, c.force_limit, True,
                            kick_scale * c.kick_force if kick else 0.0,
                            c.kick_samples if kick else 0)

    def _begin_dwell(self, a: float, duration: float, events: list[Event]) -> None:
        needs_rest, self._needs_rest = self._needs_rest, False
        if needs_rest and self.phase in ("approaching", "bisecting"):
            events.append(Progress(
                f"b={self._b:g}: the last probe ended above {PROBE_RESIDUE_FRACTION:g} x "
                f"jump_amplitude: back to rest before probing a={a:.6g}"))
            self._begin_after_rest(a, events)
            return
        if self._long_dwell and self.phase != "approaching":
            duration = max(duration, self._noisy_dwell())
        events.append(self._command(a, kick_scale=self._kick_scale))
        self._dwell = Dwell(a, duration, start=self._time, kick_scale=self._kick_scale)

    def _noisy_dwell(self) -> float:
        """A bisection dwell in the noisy regime: NOISY_DWELL, longer in proportion to h."""
        period = self._period or NOISY_DWELL_PERIOD
        return NOISY_DWELL * max(1.0, period / NOISY_DWELL_PERIOD)

    def _record(self, t: float, w: float, slope: float) -> Dwell | None:
        """Store a sample of the running dwell; returns the dwell once complete.

        The window is complete when it spans ``duration`` from its own first
        sample, not from when the gains were sent: samples answered with the
        previous gains never arrive here (the scheduler node holds them back),
        so a controller slow to take new gains would otherwise leave a window
        of a few samples.
        """
        dwell = self._dwell
        if dwell.start is None:
            dwell.start = t
        if t - dwell.start < self.config.settle:
            return None
        if dwell.times and self._period and t - dwell.times[-1] > 1.5 * self._period:
            # samples were lost: the window must be uniform, so start it again here
            for column in (dwell.times, dwell.w, dwell.slope):
                column.clear()
        dwell.times.append(t)
        dwell.w.append(w)
        dwell.slope.append(slope)
        if t - dwell.times[0] < dwell.duration:
            return None
        self._dwell = None
        return dwell

    def _measure(self, dwell: Dwell) -> Probe:
        t = np.asarray(dwell.times)
        y = np.column_stack([dwell.w, dwell.slope])
        # the bootstrap errors only matter where the sign of the growth rate is in doubt
        bootstrap = 0 if self.phase == "approaching" else BOOTSTRAP_REPLICATES
        modes = estimate_modes(t, y, count=2, band=self.config.mode_band, bootstrap=bootstrap)
        peak = float(np.max(np.abs(y[:, 0])))
        end = max(1, int(RESIDUE_FRACTION * len(t)))
        residue = float(np.max(np.abs(y[-end:, 0])))
        noise = white_noise_level(y)
        c = self.config
        # the kicked response is the window's start (its end may have grown or decayed)
        kicked = response_amplitude(y[:end, 0], noise[0])
        if self._noise is None and noise[0] > NOISY_RATIO * kicked:
            self._noise = tuple(float(v) for v in noise)
            # the kicks from now on: this response brought to the noisy regime's target
            # (no response above the noise at all: the hardest kick allowed)
            target = (NOISY_KICK_PEAK * c.jump_amplitude * dwell.kick_scale / kicked
                      if kicked > 0 else math.inf)
            self._kick_scale = min(max(target, 1.0), NOISY_KICK_SCALE)
            response = kicked * self._kick_scale / dwell.kick_scale
            self._long_dwell = noise[0] <= NOISY_LONG_DWELL_RATIO * response
        if self._noise is not None:  # the peak of noisy samples overstates the response
            residue = response_amplitude(y[-end:, 0], noise[0])
        if not modes:
            return Probe(dwell.a, math.nan, math.inf, math.nan, (), peak, residue)
        critical = max(modes, key=lambda m: m.growth_rate)
        rate = critical.growth_rate
        if abs(dwell.a) * residue >= SATURATION_FRACTION * c.force_limit and residue > kicked:
            # the response grew into the actuator's saturation, where the fit reads the
            # saturated cycle as neutral: it grew, and at least at this rate
            rate = max(rate, math.log(residue / kicked) / (t[-1] - t[0]))
        mean_square = max(float(np.mean(y[:, 0] ** 2)) - float(noise[0]) ** 2, 0.0)
        noise_error = GROWTH_RATE_ERROR_FLOOR
        if self._noise is not None:
            impulse = c.kick_force * dwell.kick_scale * c.kick_samples * self._period
            noise_error = math.hypot(noise_error, fed_back_noise_growth_error(
                (dwell.a, self._b), noise, self._period, t[-1] - t[0], impulse))
        error = math.hypot(critical.growth_rate_error, noise_error)
        return Probe(dwell.a, rate, error, critical.frequency, modes, peak,
                     residue, mean_square, kicked, critical.growth_rate_error, noise_error,
                     bootstrapped=bootstrap > 0)

    def _bracket_tolerance(self) -> float:
        """Relative width at which a bracket is closed (wider in the noisy regime)."""
        scale = NOISY_TOLERANCE_SCALE if self._noise is not None else 1.0
        return scale * self.config.tolerance

    def _block_samples(self, frequency: float) -> int:
        period = self._period or 1.0
        if not (math.isfinite(frequency) and frequency > 0):
            return 1
        return max(1, int(round(2 * math.pi / frequency / period)))

    @staticmethod
    def _sign_probability(probe: Probe) -> float:
        """Probability that the sign of the measured growth rate is right."""
        return normal_cdf(abs(probe.growth_rate) / max(probe.error, 1e-12))

    def _ahead(self, a: float, than: float) -> bool:
        """True if ``a`` lies further towards the boundary than ``than``."""
        return (a - than) * self.config.direction > 0

    def _out_of_probes(self, *, refining: bool = False) -> bool:
        c = self.config
        budget = c.max_probes + (c.max_fallback_probes if self._fallback is not None else 0)
        if refining and self._noise is not None:
            budget += NOISY_REFINEMENT_PROBES
        return self._measured >= budget
