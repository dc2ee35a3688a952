"""The approach: dwell points towards the boundary, the margin prediction, the fallback ramp."""
from __future__ import annotations

import math

from ..analysis.onset import JumpDetector, flutter_margin_prediction
from ..validation import ConvergenceError
from .config import NOMINAL_FREQUENCY, PROBE_RESIDUE_FRACTION, STRADDLE
from .events import Event, MeasuredBoundaryPoint, Progress
from .probing import Dwell, Probe
from .safeguards import mode_mismatch, pair_discontinuity


class ApproachMixin:
    """Approach from the stable side; distrust discontinuous fits; fall back to a ramp."""

    def _on_probe(self, dwell: Dwell, events: list[Event]) -> None:
        probe = self._measure(dwell)
        self._measured += 1
        self._needs_rest = probe.residue >= PROBE_RESIDUE_FRACTION * self.config.jump_amplitude
        if not math.isfinite(probe.growth_rate):
            events.append(Progress(f"b={self._b:g}: no mode found at a={probe.a:.6g}; "
                                   f"probing again"))
            if self._out_of_probes():
                self._give_up("no modes in the records", events)
            else:
                self._begin_dwell(probe.a, self.config.dwell, events)
            return
        reason = self._distrust(probe, events)
        if reason is not None:
            self._reject(probe, reason, events)
            return
        self._suspect, self._remeasured = None, 0
        self._probes.append(probe)
        # a decaying fit that did not resolve its pair may hide the growing mode; the
        # refinement's probes at the zero only feed its regression (at the zero each has a
        # 2.5 % chance of a sure wrong sign, and an end moved past the onset loses it)
        if not self._refining and (probe.resolved or probe.growth_rate > 0) and \
                self._sign_probability(probe) >= math.sqrt(self.config.confidence_level):
            if probe.growth_rate < 0:
                if self._lower is None or self._ahead(probe.a, self._lower.a):
                    self._lower = probe
                    self._kept_side = self._kept_side + 1 if self._kept_side > 0 else 1
            elif self._upper is None or self._ahead(self._upper.a, probe.a):
                self._upper = probe
                self._kept_side = self._kept_side - 1 if self._kept_side < 0 else -1
        events.append(Progress(
            f"b={self._b:g} {self.phase}: a={probe.a:.6g} growth rate {probe.growth_rate:+.5f} "
            f"+- {probe.error:.1e}, modes "
            + ", ".join(f"{m.frequency:.3f}/{m.growth_rate:+.4f}" for m in probe.pair)))
        if self.phase == "approaching":
            self._approach(probe, events)
        elif self.phase == "bisecting":
            self._bisect(events)
        else:  # confirming a supercritical onset: the growth rate past the bracket
            self._confirm_growth(probe, events)

    def _distrust(self, probe: Probe, events: list[Event]) -> str | None:
        """Why the fit of ``probe`` breaks a safeguard (:mod:`.safeguards`); None if not.

        Approach: its pair must continue the last accepted pair, unless this is
        the re-measurement of a rejected fit and agrees with it (two against one:
        the earlier point was the outlier, and is dropped). Bisection: its
        least-damped mode must be one of the stable side's pair.
        """
        c = self.config
        if self.phase == "bisecting":
            reference = self._lower.pair if self._lower is not None else ()
            return mode_mismatch(reference, probe.frequency, tolerance=c.mode_tolerance)
        if self.phase != "approaching" or not self._probes:
            return None
        reference = self._probes[-1]
        reason = self._discontinuity(reference, probe)
        if reason is None:
            return None
        suspect = self._suspect
        if suspect is None or self._discontinuity(suspect, probe) is not None:
            return reason
        self._probes.remove(reference)
        if self._lower is reference:
            self._lower = None
        if self._upper is reference:
            self._upper = None
        events.append(Progress(
            f"b={self._b:g}: two fits at a={probe.a:.6g} agree; the point at "
            f"a={reference.a:.6g} was the outlier and is dropped"))
        return None

    def _discontinuity(self, reference: Probe, probe: Probe) -> str | None:
        """Why ``probe`` does not continue ``reference`` along the approach; None if it does.

        Two decaying probes must fit the same pair (:func:`.safeguards.pair_discontinuity`).
        Once either grows, only its critical mode must be one of the other's pair
        (:func:`.safeguards.mode_mismatch`): past the onset the flutter mode's
        partner decays fast (-0.8 to -1.5 per time unit one step past it, module
        :mod:`.safeguards`), and the pencil's second most energetic mode is then
        the kicked ~89 rad/tau mode (decaying at ~-0.33), a real mode, not a
        stray fit. Measured (m = 80, h = 0.0005, 25 % over 4 sections at x = 0.49,
        b = -3, onset -273.6): stepping back from a = -400 every unstable probe
        fitted (32-33, 88-90); the probe at -300 fitted (28, 31.7) and was
        rejected three times against them, losing the point.
        """
        tolerance = self.config.mode_tolerance
        if reference.growth_rate < 0 and probe.growth_rate < 0:
            return pair_discontinuity(reference.pair, probe.pair, frequency_tolerance=tolerance)
        return (mode_mismatch(reference.pair, probe.frequency, tolerance=tolerance)
                or mode_mismatch(probe.pair, reference.frequency, tolerance=tolerance))

    def _reject(self, probe: Probe, reason: str, events: list[Event]) -> None:
        """Measure again at the same ``a``; after repeated failure ramp, or give up."""
        c = self.config
        if self._remeasured < c.max_remeasurements and not self._out_of_probes():
            self._remeasured += 1
            self._suspect = probe
            events.append(Progress(
                f"b={self._b:g} {self.phase}: fit at a={probe.a:.6g} rejected, {reason}; "
                f"measuring again ({self._remeasured}/{c.max_remeasurements})"))
            self._begin_dwell(probe.a, c.dwell, events)
            return
        self._suspect, self._remeasured = None, 0
        reason = f"{reason} at a={probe.a:.6g}, {c.max_remeasurements + 1} fits in a row"
        if self._fallback is None and self._lower is not None:
            self._start_fallback(reason, events)
        else:
            self._give_up(reason, events)

    def _start_fallback(self, reason: str, events: list[Event]) -> None:
        """Ramp from the last stable ``a`` in steps of ``fallback_step`` of ``|a|``."""
        c = self.config
        self._fallback = reason
        self._predicted = None  # refuted or unusable: no root estimate leans on it again
        events.append(Progress(
            f"b={self._b:g}: falling back to a ramp in steps of {c.fallback_step:.2%} of |a| "
            f"from the last stable a={self._lower.a:.6g}: {reason}"))
        if self.phase != "bisecting":
            self._enter("bisecting", f"fallback ramp from a={self._lower.a:.6g}", events)
        self._bisect(events)

    def _approach(self, probe: Probe, events: list[Event]) -> None:
        c = self.config
        if self._upper is not None:
            if self._lower is None:  # started past the boundary: step back
                events.append(Progress(f"b={self._b:g}: a={probe.a:.6g} is already unstable; "
                                       f"stepping back"))
                self._begin_after_rest(probe.a - c.a_step, events)
                return
            self._enter("bisecting", "the approach crossed the boundary", events)
            self._bisect(events)
            return
        approach = [p for p in self._probes if len(p.pair) == 2]
        self._predicted = None
        if len(approach) >= 2:
            recent = approach[-4:]
            try:
                prediction = flutter_margin_prediction(
                    [p.a for p in recent], [p.pair for p in recent])
            except ConvergenceError:
                prediction = None
            if prediction is not None:
                self._predicted = prediction.a
        last = probe.a
        if self._predicted is not None and len(approach) >= c.approach_points:
            distance = abs(self._predicted - last) / abs(self._predicted)
            if distance <= c.trust_region:
                events.append(Progress(f"b={self._b:g}: flutter margin predicts the onset "
                                       f"at a={self._predicted:.6g}"))
                self._enter("bisecting", f"straddling the predicted onset a={self._predicted:.6g}",
                            events)
                # first probe just short of the prediction; the next one closes the bracket
                offset = STRADDLE * self._bracket_tolerance() * abs(self._predicted)
                self._begin_dwell(self._predicted - c.direction * offset, c.dwell, events)
                return
        if self._out_of_probes():
            self._give_up("the approach did not reach the boundary", events)
            return
        step = c.a_step
        if self._predicted is not None:
            target = self._predicted - c.direction * c.approach_margin * abs(self._predicted)
            step = c.direction * min(abs(target - last), abs(c.a_step))
        self._begin_dwell(last + step, c.dwell, events)

    def _ramp(self, w: float, events: list[Event]) -> None:
        c = self.config
        if self._dwell.start is None:
            self._dwell.start = self._time
        if self._detector is None:
            self._detector = JumpDetector(self._block_samples(NOMINAL_FREQUENCY),
                                          min_amplitude=c.jump_amplitude)
        elapsed = self._time - self._dwell.start
        if elapsed >= c.settle:
            self._detector.update(w)
        if self._detector.fired:
            a = self._dwell.a
            previous = a - c.ramp_step
            low, high = sorted((previous, a))
            point = MeasuredBoundaryPoint(
                a=a, b=self._b, a_lower=low, a_upper=high, confidence_level=math.nan,
                frequency=math.nan, amplitude=self._detector.amplitude,
                subcritical=c.subcritical, confirmed=True, strategy="ramp",
                probes=self._ramp_level, sim_time=self._time - self._b_start)
            self._onset = a
            self._finish_point(point, events)
        elif elapsed >= c.settle + c.ramp_dwell:
            if self._ramp_level >= c.max_ramp_levels:
                self._give_up("the ramp ended without a jump", events)
                return
            self._ramp_level += 1
            self._begin_dwell(self._dwell.a + c.ramp_step, c.ramp_dwell, events)
