"""Dwell-and-kick probes: one ``a`` held, a kick, the free response measured."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..analysis.onset import BOOTSTRAP_REPLICATES, ModeEstimate, estimate_modes
from .config import GROWTH_RATE_ERROR_FLOOR, PROBE_RESIDUE_FRACTION, RESIDUE_FRACTION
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


@dataclass
class Dwell:
    """One dwell: gains sent at ``start``; the window after ``settle`` is recorded."""

    a: float
    duration: float
    start: float | None = None
    times: list = field(default_factory=list)
    w: list = field(default_factory=list)
    slope: list = field(default_factory=list)


def normal_cdf(z: float) -> float:
    return 0.5 * math.erfc(-z / math.sqrt(2.0))


class ProbingMixin:
    """Dwell at one ``a``, kick, record the response, fit its modes (every phase probes so)."""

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
        events.append(self._command(a))
        self._dwell = Dwell(a, duration, start=self._time)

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
        if not modes:
            return Probe(dwell.a, math.nan, math.inf, math.nan, (), peak, residue)
        critical = max(modes, key=lambda m: m.growth_rate)
        error = math.hypot(critical.growth_rate_error, GROWTH_RATE_ERROR_FLOOR)
        return Probe(dwell.a, critical.growth_rate, error, critical.frequency, modes, peak,
                      residue)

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

    def _out_of_probes(self) -> bool:
        c = self.config
        budget = c.max_probes + (c.max_fallback_probes if self._fallback is not None else 0)
        return self._measured >= budget
