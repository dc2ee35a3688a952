"""Confirmation: a point is published only once the far side of its bracket is shown unstable."""
from __future__ import annotations

from statistics import NormalDist

from .events import BoundaryFound, Event, MeasuredBoundaryPoint, Progress
from .probing import Probe


class ConfirmationMixin:
    """Confirm a bracket (a subcritical jump, or growth past it) and publish the point."""

    def _point(self, *, amplitude: float, subcritical: bool, confirmed: bool,
               frequency: float) -> MeasuredBoundaryPoint:
        lo, hi = self._lower, self._upper
        # the interval holds the bracket and the regression's zero to the confidence level
        spread = NormalDist().inv_cdf(0.5 + 0.5 * self.config.confidence_level) * self._onset_error
        low = min(lo.a, hi.a, self._onset - spread)
        high = max(lo.a, hi.a, self._onset + spread)
        return MeasuredBoundaryPoint(
            a=self._onset, b=self._b, a_lower=low, a_upper=high,
            confidence_level=self._confidence(), frequency=frequency, amplitude=amplitude,
            subcritical=subcritical, confirmed=confirmed, strategy="margin",
            probes=self._measured, sim_time=self._time - self._b_start)

    def _confirm_jump(self, w: float, events: list[Event]) -> None:
        c = self.config
        detector = self._detector
        if self._time - self._confirm_start < c.settle:
            return
        detector.update(w)
        if detector.fired and self._jump_time is None:
            self._jump_time = self._time
            events.append(Progress(f"b={self._b:g}: jump to |w|={detector.amplitude:.3g} "
                                   f"after {self._time - self._confirm_start:.3g} time units"))
        peaks = detector.block_peaks
        if self._jump_time is not None:
            settled = len(peaks) >= 3 and abs(peaks[-1] - peaks[-2]) <= 0.02 * peaks[-1] \
                and abs(peaks[-2] - peaks[-3]) <= 0.02 * peaks[-1]
            if settled or self._time - self._jump_time >= c.confirm_duration:
                self._finish_point(self._point(
                    amplitude=peaks[-1], subcritical=True, confirmed=True,
                    frequency=self._upper.frequency), events)
        elif self._time - self._confirm_start >= c.confirm_duration:
            events.append(Progress(f"b={self._b:g}: no jump within {c.confirm_duration:g} "
                                   f"time units past the bracket"))
            if self._fallback is None:
                self._refute_unstable_end(events)
                return
            self._finish_point(self._point(
                amplitude=detector.amplitude, subcritical=False, confirmed=False,
                frequency=self._upper.frequency), events)

    def _refute_unstable_end(self, events: list[Event]) -> None:
        """No jump past the bracket: its unstable end read the wrong sign; ramp from the stable one.

        Under sensor noise a long dwell well short of the onset decays into the
        fed-back noise, whose random walk the fit can read as growth with an error
        valid only near the onset (measured, h = 0.001, 21 % over 4 sections at
        x = 0.63, b = 0: +0.077 +- 0.025 at 2.6 % short of the onset, where the
        growth rate is ~-0.2). The bracket closed on that end, and the point was
        published 2.7 % off, unconfirmed. The refuted end leaves the probes (the
        regression line must not lean on it) and the sweep ramps from the last
        stable ``a`` (:meth:`.approach.ApproachMixin._start_fallback`).
        """
        refuted = self._upper
        self._probes.remove(refuted)
        self._upper, self._kept_side, self._detector = None, 0, None
        self._refining = False
        self._start_fallback(f"the bracket's unstable end a={refuted.a:.6g} was refuted: no "
                             f"jump at a={self._a:.6g} past it", events)

    def _confirm_growth(self, probe: Probe, events: list[Event]) -> None:
        confirmed = probe.growth_rate > 0
        if not confirmed:
            events.append(Progress(f"b={self._b:g}: growth rate {probe.growth_rate:+.5f} past "
                                   f"the bracket is not positive"))
        amplitude = max((m.amplitudes[0] for m in probe.pair), default=0.0)
        self._finish_point(self._point(
            amplitude=amplitude, subcritical=False, confirmed=confirmed,
            frequency=self._upper.frequency), events)

    def _finish_point(self, point: MeasuredBoundaryPoint, events: list[Event]) -> None:
        self.points.append(point)
        events.append(BoundaryFound(point))
        events.append(Progress(
            f"b={point.b:g}: boundary point a={point.a:.6g} in [{point.a_lower:.6g}, "
            f"{point.a_upper:.6g}] after {point.sim_time:.3g} time units, {point.probes} probes"))
        self._start_recovery(events)
