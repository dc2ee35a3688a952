"""Bisection: safeguarded regula falsi on the growth rate between a stable and an unstable probe."""
from __future__ import annotations

import math

import numpy as np

from ..analysis.onset import JumpDetector
from .config import (
    BRACKET_GUARD,
    CLOSE_FRACTION,
    NOISY_ROOT_ERROR,
    NOISY_ROOT_PROBES,
    PROBE_OVERSHOOT,
    SECANT_SPAN,
)
from .events import Event, Progress
from .probing import normal_cdf
from .safeguards import fallback_probe, illinois_root, mode_mismatch


class BisectionMixin:
    """Close the bracket on the growth rate's sign change (Illinois regula falsi, safeguarded)."""

    def _bisect(self, events: list[Event]) -> None:
        c = self.config
        lo, hi = self._lower, self._upper
        closed = lo is not None and hi is not None and \
            abs(hi.a - lo.a) <= self._bracket_tolerance() * max(abs(lo.a), abs(hi.a))
        if closed and self._drop_unbootstrapped_ends(events):
            if not self._out_of_probes():
                self._begin_dwell(self._next_probe(), c.dwell, events)
                return
        elif closed:
            refine = self._refinement() if not self._out_of_probes(refining=True) else None
            if refine is None:
                self._bracketed(events)
                return
            self._refining = True
            events.append(Progress(f"b={self._b:g}: the noisy point is not yet within the "
                                   f"tolerance; probing again at a={refine:.6g}"))
            self._begin_dwell(refine, c.dwell, events)
            return
        if self._out_of_probes():
            if self._noise is not None and self._noisy_point(events):
                return
            self._give_up("the probe budget ran out before the tolerance", events)
            return
        dropped = self._dropped_upper
        if hi is None and lo is not None and self._fallback is None and dropped is not None \
                and not self._ahead(dropped.a, lo.a):
            # measured: an approach probe read +0.18 +- 0.03 7 % short of the onset; the
            # bisection's small steps from there ran out of probes before reaching it
            self._start_fallback(f"the approach probe's growth at a={dropped.a:.6g} was "
                                 f"refuted: a={lo.a:.6g} is stable", events)
            return
        if hi is None and lo is not None and self._fallback is None and (
                self._predicted is None or not self._ahead(self._predicted, lo.a)):
            self._start_fallback(
                "the flutter-margin prediction was not confirmed: "
                f"a={lo.a:.6g} at or past it is stable", events)
            return
        self._begin_dwell(self._next_probe(), c.dwell, events)

    def _drop_unbootstrapped_ends(self, events: list[Event]) -> bool:
        """Under noise, a bracket closes only on ends whose errors hold their fits' scatter.

        An approach probe's dwell is short and its error is the fed-back noise's
        alone (no bootstrap). Measured (h = 0.0005 and 0.001, 0.1 % noise): such a
        probe 0.35-0.55 % past the onset read a sure decay (-0.11 +- 0.024 and
        -0.17 +- 0.059) and stayed the stable end, so the point lay 0.45-0.55 %
        past the onset while the bisection's own probes near it all grew. Such
        an end is dropped, and the bisection measures that side again; a stable
        probe there refutes a dropped unstable end, and the sweep ramps
        (:meth:`_bisect`). True if one was dropped.
        """
        if self._noise is None:
            return False
        dropped = False
        for side in ("_lower", "_upper"):
            end = getattr(self, side)
            if not end.bootstrapped:
                setattr(self, side, None)
                dropped = True
                if side == "_upper":
                    self._dropped_upper = end
                events.append(Progress(
                    f"b={self._b:g}: the approach probe at a={end.a:.6g} is no bracket end "
                    f"under sensor noise (its short dwell has no bootstrap error); measuring "
                    f"that side again"))
        if dropped:
            self._kept_side = 0
        return dropped

    def _noisy_point(self, events: list[Event]) -> bool:
        """Out of probes under sensor noise: publish what the probes show, if anything.

        The honest errors may not allow the tolerance within the budget. With a
        bracket of sure signs, that bracket is the point (its width the
        uncertainty); without one, the probes' fitted signs give a bracket whose
        point is published unconfirmed (its confidence says how unsure). False
        if no stable probe lies short of an unstable one.
        """
        lo, hi = self._lower, self._upper
        if lo is not None and hi is not None:
            events.append(Progress(
                f"b={self._b:g}: the probe budget ran out before the tolerance under sensor "
                f"noise; the point keeps the bracket [{lo.a:.6g}, {hi.a:.6g}]"))
            self._bracketed(events)
            return True
        finite = [p for p in self._probes if math.isfinite(p.growth_rate)]
        stable = [p for p in finite if p.growth_rate < 0]
        growing = [p for p in finite if p.growth_rate > 0]
        if not stable or not growing:
            return False
        lo = lo or max(stable, key=lambda p: p.a * self.config.direction)
        hi = hi or min(growing, key=lambda p: p.a * self.config.direction)
        if not self._ahead(hi.a, lo.a):
            return False
        self._lower, self._upper = lo, hi
        self._onset = lo.a - lo.growth_rate * (hi.a - lo.a) / (hi.growth_rate - lo.growth_rate)
        events.append(Progress(
            f"b={self._b:g}: the probe budget ran out under sensor noise without sure signs; "
            f"unconfirmed point a={self._onset:.6g} from [{lo.a:.6g}, {hi.a:.6g}]"))
        self._finish_point(self._point(amplitude=max(lo.peak, hi.peak), subcritical=False,
                                       confirmed=False, frequency=hi.frequency), events)
        return True

    def _refinement(self) -> float | None:
        """Under noise, where to probe again before the bracket's point is published.

        The regression's zero while its standard error exceeds
        :data:`.config.NOISY_ROOT_ERROR` tolerances (the secant's zero while too
        few probes lie near the bracket for a line); None once the point is that
        sure, without noise, under noise too strong for the long dwells
        (:data:`.config.NOISY_LONG_DWELL_RATIO`: the tolerance is out of reach
        there, and more probes only use up the time), or when the probes near
        the bracket give no zero: the line contradicts an end's sign, and more
        probes in the bracket cannot mend that (measured: 40 probes at its middle,
        all decaying, for an unstable end read 2 sigma from its true sign).
        """
        if self._noise is None or not self._long_dwell:
            return None
        neighbourhood = self._bracket_neighbourhood()
        if len(neighbourhood[2]) < 3:
            return self._root_estimate()
        fit = self._regression_root(neighbourhood)
        if fit is None:
            return None
        root, error, probes = fit
        if probes >= NOISY_ROOT_PROBES and \
                error <= NOISY_ROOT_ERROR * self.config.tolerance * abs(root):
            return None
        return root

    def _root_estimate(self) -> float | None:
        """The best estimate of the onset from the probes so far.

        The secant through the two probes with the smallest ``|growth rate|``
        when they lie within :data:`SECANT_SPAN` tolerances of each other (the
        growth rate is close to linear there); otherwise the flutter-margin
        prediction, since the growth rate bends sharply within ~1 % of the
        onset and a secant from far points overshoots.
        """
        finite = [p for p in self._probes if math.isfinite(p.growth_rate)]
        near = sorted(finite, key=lambda p: abs(p.growth_rate))[:2]
        root = None
        if len(near) == 2 and near[0].growth_rate != near[1].growth_rate:
            p, q = near
            if abs(q.a - p.a) <= SECANT_SPAN * self._bracket_tolerance() * abs(p.a):
                root = p.a - p.growth_rate * (q.a - p.a) / (q.growth_rate - p.growth_rate)
            elif self._predicted is None:
                root = p.a - p.growth_rate * (q.a - p.a) / (q.growth_rate - p.growth_rate)
            else:
                root = self._predicted
        return root if root is not None and math.isfinite(root) else None

    def _regression_root(self, neighbourhood=None) -> tuple[float, float, int] | None:
        """The zero of a weighted line through the probes near the bracket, its error, the probes.

        Under sensor noise every probe near the onset carries an error of ~0.01,
        so the secant through two of them is as uncertain; the line fitted (weights
        ``1 / error^2``) through all within one bracket width of the bracket's
        middle uses the probes the bisection paid for there (farther ones bend the
        line: the growth rate is not linear in ``a`` over ~1 %, and a probe far
        past the onset grows into the nonlinear range within its dwell). The
        larger kicks of the noisy regime (responses up to ~8e-3) make the cubic
        shift the gain by up to 0.1 % of ``a``: each probe counts at its
        effective gain (:meth:`.probing.Probe.effective_gain`), so the zero is the
        linear loop's. The standard error propagates the line's covariance
        (scaled up by the reduced chi-square when the probes scatter more than
        their errors say) to the zero. None if the line does not rise towards
        the boundary or its zero lies more than a bracket width from the
        bracket's middle (it may leave the bracket: an end's sure sign can be wrong).
        ``neighbourhood`` is :meth:`_bracket_neighbourhood`'s, if the caller has it.
        """
        c = self.config
        middle, reach, near = neighbourhood or self._bracket_neighbourhood()
        if len(near) < 3:
            return None
        a = np.array([p.effective_gain(c.beta, c.gamma) for p in near]) - middle
        weights = np.array([1.0 / p.error for p in near])
        design = np.column_stack([np.ones_like(a), a]) * weights[:, None]
        rates = np.array([p.growth_rate for p in near]) * weights
        (offset, slope), *_ = np.linalg.lstsq(design, rates, rcond=None)
        if not slope * c.direction > 0:
            return None
        root = middle - offset / slope
        if not abs(root - middle) <= reach:  # a bracket end's wrong sign may leave it outside
            return None
        chi2 = float(np.sum((design @ (offset, slope) - rates) ** 2))
        covariance = np.linalg.inv(design.T @ design) * max(1.0, chi2 / (len(near) - 2))
        gradient = np.array([-1.0 / slope, offset / slope ** 2])  # of root - middle
        return float(root), float(math.sqrt(gradient @ covariance @ gradient)), len(near)

    def _bracket_neighbourhood(self) -> tuple[float, float, list]:
        """The bracket's middle, its width, and the probes within that width of the middle.

        Bootstrapped probes only (the line's): an approach probe's error misses
        its fit's scatter.
        """
        middle = 0.5 * (self._lower.a + self._upper.a)
        reach = abs(self._upper.a - self._lower.a)
        return middle, reach, [p for p in self._probes if p.bootstrapped and
                               math.isfinite(p.growth_rate) and abs(p.a - middle) <= reach]

    def _next_probe(self) -> float:
        """Where to probe next: close the bracket to the tolerance with confident ends.

        The root is estimated by the secant through the probes nearest it
        (safeguarded: inside a known bracket, else Illinois regula falsi on
        its ends, bisection when that stalls). A probe meant to close the
        bracket from one side is put as far from the root as the tolerance
        allows, so its growth rate is as large, and its sign as sure, as possible.
        """
        c = self.config
        d = c.direction
        lo, hi = self._lower, self._upper
        root = self._root_estimate()
        if lo is not None and hi is not None:
            low, high = sorted((lo.a, hi.a))
            guard = BRACKET_GUARD * (high - low)
            if abs(self._kept_side) >= 3:  # one end kept three times: bisect
                return 0.5 * (lo.a + hi.a)
            if root is None or not low + guard <= root <= high - guard:
                root = illinois_root(lo.a, lo.growth_rate, hi.a, hi.growth_rate,
                                     self._kept_side)
        elif root is None:
            known = lo if lo is not None else hi
            root = known.a + (c.a_step if lo is not None else -c.a_step) * 0.1
        span = self._bracket_tolerance() * abs(root)
        up = root + d * PROBE_OVERSHOOT * span
        if lo is not None and self._ahead(lo.a + d * CLOSE_FRACTION * span, up):
            up = lo.a + d * CLOSE_FRACTION * span
        down = root - d * PROBE_OVERSHOOT * span
        if hi is not None and self._ahead(down, hi.a - d * CLOSE_FRACTION * span):
            down = hi.a - d * CLOSE_FRACTION * span
        if hi is None:
            if lo is None:
                return up
            if self._fallback is not None:
                last = self._probes[-1].a  # past lo when its sign was in doubt
                base = last if self._ahead(last, lo.a) else lo.a
                return fallback_probe(base, c.fallback_step, d)
            bound = fallback_probe(lo.a, c.trust_region, d)
            if not self._ahead(up, lo.a):
                up = lo.a + d * CLOSE_FRACTION * span
            return bound if self._ahead(up, bound) else up
        if lo is None:
            return down
        # both ends known but too far apart: the side that leaves the narrower bracket
        candidate = down if abs(hi.a - down) <= abs(up - lo.a) else up
        low, high = sorted((lo.a, hi.a))
        guard = BRACKET_GUARD * (high - low)
        return min(max(candidate, low + guard), high - guard)

    def _bracketed(self, events: list[Event]) -> None:
        c = self.config
        lo, hi = self._lower, self._upper
        mismatch = mode_mismatch(lo.pair, hi.frequency, tolerance=c.mode_tolerance)
        if mismatch is not None:  # a point needs one mode on both sides of its bracket
            self._give_up(f"the bracket's unstable end is another mode: {mismatch}", events)
            return
        low, high = sorted((lo.a, hi.a))
        fit = self._regression_root() if self._noise is not None else None
        self._onset, self._onset_error = fit[:2] if fit is not None else (None, 0.0)
        if self._onset is None:
            self._onset = self._root_estimate()
            if self._onset is None or not low <= self._onset <= high:
                slope = (hi.growth_rate - lo.growth_rate) / (hi.a - lo.a)
                self._onset = lo.a - lo.growth_rate / slope
        events.append(Progress(
            f"b={self._b:g}: onset bracketed in [{lo.a:.6g}, {hi.a:.6g}], "
            f"interpolated a={self._onset:.6g}"))
        a_confirm = hi.a + c.direction * c.confirm_offset * abs(hi.a)
        if c.subcritical:
            self._enter("confirming", f"waiting for the jump at a={a_confirm:.6g}", events)
            events.append(self._command(a_confirm, kick_scale=c.confirm_kick_scale))
            self._confirm_start = self._time
            # the jump is measured against the kicked responses of the bracketing probes,
            # not their peaks: an unstable end grows over its window (x2.3 over a noisy
            # 18-unit dwell at h = 0.001), and JUMP_RATIO x that peak (0.07) lay above the
            # limit cycle (0.064): no jump was seen and the point went out unconfirmed
            self._detector = JumpDetector(self._block_samples(hi.frequency),
                                          min_amplitude=c.jump_amplitude,
                                          reference=max(lo.kicked, hi.kicked))
            self._jump_time = None
        else:
            self._enter("confirming", f"measuring the growth rate at a={a_confirm:.6g}", events)
            self._begin_dwell(a_confirm, c.dwell, events)

    def _confidence(self) -> float:
        lo, hi = self._lower, self._upper
        tiny = 1e-12
        z_lo = -lo.growth_rate / max(lo.error, tiny)
        z_hi = hi.growth_rate / max(hi.error, tiny)
        return float(normal_cdf(z_lo) * normal_cdf(z_hi))
