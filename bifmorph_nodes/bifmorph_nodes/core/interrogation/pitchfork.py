"""The pitchfork (divergence) sweep: locate where a real mode's growth rate changes sign.

A station off the flutter mode's antinode (x = 1/4) has no flutter Hopf point
for a in [-3000, 0]; its loop diverges at positive a: a real eigenvalue
crosses zero (NOTES.md, :mod:`..analysis.onset`). The flutter sweep
(:class:`.scheduler.SweepScheduler`) follows an oscillating pair and cannot
see it, so a supercritical pitchfork is swept here, one ``b`` at a time, with
the same configuration, events and interface:

1. *approaching*: dwell-and-kick probes from ``a_start`` in steps of
   ``a_step`` (positive: towards the divergence); each probe's free response
   gives its non-oscillating modes (``estimate_modes(..., real=True)``); a
   probe is unstable when the largest real growth rate is positive by more
   than its error, or when ``|w|`` reached ``jump_amplitude`` (the panel left
   for a buckled state). Before the split into two real modes (~0.2 % short
   of the onset at x = 1/4) the critical mode still oscillates: no real mode,
   a stable probe. A first probe already unstable (a damage moved the divergence
   below ``a_start``) steps back by ``a_step`` after a recovery until a probe is
   stable (never past ``a = 0``). A probe that follows a stable one near the onset
   starts from its residual, the critical mode (:data:`RESIDUAL_FRACTION`); a probe
   whose fastest real mode is too weak to judge is measured again once, with the kick
   reversed (:data:`MIN_REAL_ENERGY`).
2. *bisecting*: regula falsi on the real growth rate between the last stable
   and the first unstable probe (bisection while the stable end has no real
   mode), until the bracket is narrower than ``tolerance`` of ``|a|``. The
   point is the zero of the growth rate interpolated in the bracket.
3. *confirming* (subcritical design only, below): the jump and its hysteresis.
4. *recovering*: after an unstable probe and after the point, the feedback
   is cut until ``|w|`` stayed below ``rest_amplitude`` for :data:`REST_WINDOW`.

The subcritical design (:func:`.pitchfork_jump.subcritical_design`: ``beta w^3 -
gamma w^5`` of the sign of ``a_step``) makes the state jump at the onset to the
bifurcated static equilibrium; once the bracket is narrow, *confirming* kicks
the panel ``confirm_offset`` past the bracket, waits for the jump, then moves
``a`` back to the bracket's stable end to see the hysteresis
(:class:`.pitchfork_jump.JumpConfirmation`). A panel that does not jump, or
falls back, gives an unconfirmed point that is not subcritical. Recovery
(``recovery = 'fold'``): ``a`` moves ``recovery_margin`` of ``|a|`` short of
the onset, past the fold where only the undeflected panel is stable, and the
feedback is cut only if the panel is not at rest after ``recovery_timeout``;
``'cut'``: the feedback is cut at once.

Safety as in the flutter sweep: ``|w| >= amplitude_limit`` cuts the feedback,
then aborts or recovers and moves on (``on_limit``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..analysis.onset import BOOTSTRAP_REPLICATES, estimate_modes
from ..validation import ParameterError, require_sorted_finite
from .config import BRACKET_GUARD, GROWTH_RATE_ERROR_FLOOR, SweepConfig
from .events import (
    BoundaryFound,
    Event,
    GainsCommand,
    MeasuredBoundaryPoint,
    PhaseChange,
    Progress,
    StatusMixin,
    SweepStatus,
)
from .pitchfork_jump import (
    STAGE_HYSTERESIS,
    STAGE_JUMP,
    JumpConfirmation,
    subcritical_design,
)
from .probing import normal_cdf
from .safeguards import illinois_root

#: Kind of the boundary points this sweep locates.
KIND_PITCHFORK = "pitchfork"
#: Real modes that carry less than this share of a probe's slow signal are not
#: judged (a trace of the fast partner mode, or round-off), unless the sign of their
#: growth rate is sure (:data:`DECISIVE_SIGMAS`): a resolved growing mode is an
#: instability however little of the window it fills. A weak mode of unsure sign that
#: grows faster than a stable probe's judged one makes the probe *ambiguous*: it is
#: measured again once, with the kick reversed. Measured, seed-1616 map campaign: a kick
#: on the panel's residual cancelled the critical mode (+0.016 +- 0.003, +0.39 +- 0.004,
#: -0.016 +- 0.027) to 0.06-0.3 % of the energy; the probe read its fast partner (-1.05)
#: and was called stable 0.1-1 % past the divergence, and those points became false
#: damages.
MIN_REAL_ENERGY = 0.01
#: Growth rate errors that make a probe's sign certain (normal quantile).
DECISIVE_SIGMAS = 3.0
#: A probe that follows a stable one whose real mode kept at least this share of its
#: amplitude over the probe (past the split of the pair: the critical mode, nearly
#: undamped near the onset) starts from that residual: no kick while ``|w|`` holds this
#: share of the last kicked probe's peak, else a kick the residual's way, never against
#: it (which can cancel it). Before the split the pair decays at its damping (~-0.5:
#: 0.45 of its amplitude left) and the residual is no guide: plain kick.
RESIDUAL_FRACTION = 0.5
#: Time |w| must stay below ``rest_amplitude`` to count as rest (tau): two periods of
#: the free panel's first mode (omega = 7.9 at x = 1/4, a = 0), so a zero crossing of
#: a ringing panel is not taken for rest (measured: with 0.05 the next probe started
#: on a deflected panel and read 57.30, short of a* = 57.445, as diverging).
REST_WINDOW = 1.6


def _rate_error(mode) -> float:
    """A fitted mode's growth rate error with the model-error floor."""
    return math.hypot(mode.growth_rate_error, GROWTH_RATE_ERROR_FLOOR)


@dataclass(frozen=True)
class RealProbe:
    """One dwell probe: its ``a``, the largest real growth rate (None: no real mode), its
    error, whether the probe was unstable, the peak ``|w|`` of its record and whether it
    was ambiguous (:data:`MIN_REAL_ENERGY`)."""

    a: float
    growth_rate: float | None
    error: float
    unstable: bool
    peak: float
    ambiguous: bool = False


class PitchforkSweep(StatusMixin):
    """The pitchfork sweep state machine (see the module notes).

    Parameters
    ----------
    config : SweepConfig
        ``a_start`` on the stable side and ``a_step`` towards the divergence;
        ``beta``, ``gamma``: one of the two designs (:func:`subcritical_design`).

    Same interface as :class:`.scheduler.SweepScheduler`: :meth:`start`,
    :meth:`on_sample`, :meth:`stop`, :meth:`restart_current`, :meth:`status`,
    :attr:`phase`, :attr:`points`, :attr:`config`.
    """

    def __init__(self, config: SweepConfig):
        if not isinstance(config, SweepConfig):
            raise ParameterError(f"config must be a SweepConfig, got {type(config).__name__}")
        #: True: the subcritical design (the jump is confirmed and measured).
        self.subcritical = subcritical_design(config)
        self.config = config
        self.phase = "idle"
        self.points: list[MeasuredBoundaryPoint] = []
        self._queue: list[float] = []
        self._b: float | None = None
        self._a: float | None = None
        self._last_step: int | None = None
        self._time: float | None = None
        self._record: list[tuple[float, float, float]] = []
        self._probe_start: float | None = None
        self._rest_since: float | None = None
        self._recovery_start: float | None = None
        self._after_rest = ""
        self._b_start = 0.0
        self._probes: list[RealProbe] = []
        self._lower: RealProbe | None = None
        self._upper: RealProbe | None = None
        #: +n: the stable end replaced n times in a row (the unstable one kept), -n: the other
        self._kept_side = 0
        self._enabled = False  # whether the last command closed the loop
        self._displacement = 0.0  # the last sample's w
        self._kick_peak: float | None = None  # peak |w| of this b's last kicked probe
        self._kick = 0.0  # the current probe's kick force
        self._repeated = False  # whether the current probe measures an ambiguous one again
        self._jump = JumpConfirmation(config, REST_WINDOW)  # the subcritical confirmation
        self._jumped: float | None = None  # the settled |w| of the jump

    # -- control ---------------------------------------------------------------------

    def start(self, b_values=None) -> list[Event]:
        """Begin a sweep over ``b_values`` (default: the config's)."""
        values = self.config.b_values if b_values is None else \
            require_sorted_finite("b_values", b_values)
        self._queue = list(values)
        return self._next_b([])

    def stop(self) -> list[Event]:
        """Abort now: cut the feedback."""
        if self.phase in ("idle", "done", "aborted"):
            return []
        events: list[Event] = [self._cut()]
        self._enter("aborted", "stopped on request", events)
        return events

    def restart_current(self) -> list[Event]:
        """Measure the current ``b`` again from the start, after rest (a plant fault)."""
        if self.phase in ("idle", "done", "aborted") or self._b is None:
            return []
        self._queue.insert(0, self._b)
        events: list[Event] = []
        self._recover("next", events)
        return events

    def status(self) -> SweepStatus:
        """Phase, gains, bracket and the last probe's real growth rate."""
        return self._status(predicted_a=None, frequencies=(), probes=len(self._probes))

    # -- samples -----------------------------------------------------------------------

    def on_sample(self, step: int, sim_time: float, displacement: float,
                  slope: float) -> list[Event]:
        """Feed one sensor sample; returns the events it causes (often none)."""
        if self.phase in ("idle", "done", "aborted"):
            return []
        if self._last_step is not None and step <= self._last_step:
            return []
        self._last_step, self._time, self._displacement = step, sim_time, displacement
        c = self.config
        events: list[Event] = []
        if self.phase == "recovering":  # cut, or short of the fold
            self._rest(displacement, events)
            return events
        if not (math.isfinite(displacement) and math.isfinite(slope)) or \
                abs(displacement) >= c.amplitude_limit:
            self._on_limit(displacement, events)
            return events
        if self.phase == "confirming":
            self._confirm(displacement, events)
            return events
        if self._probe_start is None:
            self._probe_start = sim_time
        if sim_time - self._probe_start < c.settle:
            return events
        self._record.append((sim_time, displacement, slope))
        if abs(displacement) >= c.jump_amplitude or \
                sim_time - self._probe_start >= c.settle + c.dwell:
            self._on_probe(self._measure(), events)
        return events

    # -- probes ------------------------------------------------------------------------

    def _begin_probe(self, a: float, events: list[Event], kick: float | None = None) -> None:
        """Close the loop at ``a`` with ``kick`` (default: :meth:`_next_kick`)."""
        self._kick = self._next_kick() if kick is None else kick
        self._a, self._record, self._probe_start = a, [], None
        events.append(self._command(a, self._kick))

    def _next_kick(self) -> float:
        """The configured kick, or on the residual of a stable probe before none, or one
        the residual's way (:data:`RESIDUAL_FRACTION`)."""
        c, w = self.config, self._displacement
        if not self._holds_critical_mode():
            return c.kick_force
        if abs(w) >= RESIDUAL_FRACTION * self._kick_peak:
            return 0.0
        return math.copysign(c.kick_force, w)

    def _holds_critical_mode(self) -> bool:
        """Whether the panel carries the last probe's slow real mode: the loop stayed
        closed after a stable probe whose mode kept RESIDUAL_FRACTION of its amplitude."""
        if not (self._enabled and self._probes and self._kick_peak is not None):
            return False
        last, c = self._probes[-1], self.config
        return not last.unstable and last.growth_rate is not None and \
            last.growth_rate * (c.settle + c.dwell) >= math.log(RESIDUAL_FRACTION)

    def _command(self, a: float, kick_force: float = 0.0) -> GainsCommand:
        """Close the loop at ``a`` (with a kick if ``kick_force``)."""
        c = self.config
        self._a, self._enabled = a, True
        return GainsCommand(a, self._b, c.beta, c.gamma, c.force_limit, True, kick_force,
                            c.kick_samples if kick_force else 0)

    def _measure(self) -> RealProbe:
        data = np.array(self._record)
        peak = float(np.abs(data[:, 1]).max())
        if self._kick:
            self._kick_peak = peak
        if peak >= self.config.jump_amplitude:  # diverged during the dwell: unstable
            return RealProbe(self._a, None, math.inf, True, peak)
        fitted = estimate_modes(data[:, 0], data[:, 1:], count=2, real=True,
                                bootstrap=BOOTSTRAP_REPLICATES)  # fastest growing first
        judged = [m for m in fitted if m.energy_fraction >= MIN_REAL_ENERGY or
                  abs(m.growth_rate) >= DECISIVE_SIGMAS * _rate_error(m)]
        if not judged:  # the critical mode still oscillates: the stable side
            return RealProbe(self._a, None, 0.0, False, peak)
        top = judged[0]
        unstable = top.growth_rate > 0
        ambiguous = not unstable and fitted[0] is not top
        return RealProbe(self._a, top.growth_rate, _rate_error(top), unstable, peak, ambiguous)

    def _on_probe(self, probe: RealProbe, events: list[Event]) -> None:
        c = self.config
        if probe.ambiguous and not self._repeated:
            self._repeated = True
            events.append(Progress(f"b={self._b:g}: a={probe.a:.6g}: a weak real mode of "
                                   f"unsure sign grows faster than the judged one "
                                   f"(sigma = {probe.growth_rate:.4g}); measuring again with "
                                   f"the kick reversed"))
            self._begin_probe(probe.a, events, kick=-(self._kick or c.kick_force))
            return
        self._repeated = False
        self._probes.append(probe)
        rate = "no real mode" if probe.growth_rate is None else f"sigma = {probe.growth_rate:.4g}"
        events.append(Progress(f"b={self._b:g}: a={probe.a:.6g}: {rate}"
                               f"{' (unstable)' if probe.unstable else ''}"))
        if probe.unstable:
            self._upper, self._kept_side = probe, min(self._kept_side, 0) - 1
        else:
            self._lower, self._kept_side = probe, max(self._kept_side, 0) + 1
        if self._upper is None:
            if len(self._probes) >= c.max_probes:
                self._give_up(f"no divergence within {c.max_probes} probes", events)
                return
            self._begin_probe(probe.a + c.a_step, events)
            return
        if self._lower is None:  # started past the divergence: step back, as the Hopf sweep does
            back = probe.a - c.a_step
            if back * probe.a <= 0 or len(self._probes) >= c.max_probes:
                self._give_up(f"unstable already at a = {probe.a:g} (from a_start = "
                              f"{c.a_start:g}, in steps of {c.a_step:g})", events)
                return
            events.append(Progress(f"b={self._b:g}: a={probe.a:.6g} is already unstable; "
                                   f"stepping back to a={back:.6g}"))
            self._recover("back", events)
            return
        lower, upper = self._lower, self._upper
        if abs(upper.a - lower.a) <= c.tolerance * abs(upper.a):
            if self.subcritical:
                self._begin_confirmation(events)
            else:
                self._found(upper.peak, False, None, events)
            return
        if len(self._probes) >= c.max_probes:
            self._give_up(f"bracket still {abs(upper.a - lower.a):.3g} wide after "
                          f"{c.max_probes} probes", events)
            return
        if self.phase != "bisecting":
            self._enter("bisecting", f"b={self._b:g}: divergence between a={lower.a:.6g} "
                        f"and {upper.a:.6g}", events)
        if probe.unstable:
            self._recover("bisect", events)  # a diverging probe leaves the panel deflected
            return
        self._begin_probe(self._next_a(), events)

    def _zero_estimate(self) -> float:
        """Where the real growth rate crosses zero: the secant through the bracket's ends
        (Illinois: an end kept twice in a row counts at half its growth rate, once more
        for each further time, else the secant of the curved growth rate creeps from one
        side: measured, brackets at b = 10 still 2-4 tolerances wide after 32 probes), or
        its middle while the stable end has no real mode."""
        lower, upper = self._lower, self._upper
        if lower.growth_rate is None or upper.growth_rate is None or \
                not upper.growth_rate > lower.growth_rate:
            return 0.5 * (lower.a + upper.a)
        return illinois_root(lower.a, lower.growth_rate, upper.a, upper.growth_rate,
                             self._kept_side)

    def _next_a(self) -> float:
        a = self._zero_estimate()
        low, high = sorted((self._lower.a, self._upper.a))
        guard = BRACKET_GUARD * (high - low)  # Illinois-style: never glued to an end
        return min(max(a, low + guard), high - guard)

    # -- the subcritical jump ------------------------------------------------------------

    def _begin_confirmation(self, events: list[Event]) -> None:
        c = self.config
        a = self._upper.a + c.direction * c.confirm_offset * abs(self._upper.a)
        self._enter("confirming", f"b={self._b:g}: kicked past the bracket, a={a:.6g}: "
                    f"waiting for the jump", events)
        events.append(self._command(a, c.kick_force * c.confirm_kick_scale))
        self._jumped = None
        self._jump.begin(STAGE_JUMP, self._time)

    def _confirm(self, w: float, events: list[Event]) -> None:
        verdict = self._jump.feed(self._time, w)
        if verdict is None:
            return
        if verdict.stage == STAGE_JUMP:
            if verdict.settled is None:
                events.append(Progress(f"b={self._b:g}: no settled jump within "
                                       f"{self.config.confirm_duration:g} time units past "
                                       f"the bracket"))
                self._found(verdict.largest, False, False, events)
                return
            self._jumped = verdict.settled
            events.append(Progress(f"b={self._b:g}: jumped to |w| = {verdict.settled:.4g} at "
                                   f"a={self._a:.6g}; back to a={self._lower.a:.6g}, "
                                   f"short of the onset (hysteresis)"))
            events.append(self._command(self._lower.a))
            self._jump.begin(STAGE_HYSTERESIS, self._time)
        elif verdict.settled is not None:
            self._found(verdict.settled, True, True, events)
        else:
            events.append(Progress(
                f"b={self._b:g}: the jumped panel "
                f"{'fell back' if verdict.fell_back else 'did not settle'} at a={self._a:.6g}, "
                f"short of the onset: no hysteresis"))
            self._found(self._jumped, False, False, events)

    def _found(self, amplitude: float, subcritical: bool, confirmed: bool | None,
               events: list[Event]) -> None:
        """Publish the point; ``confirmed`` None: confirmed when both bracket ends' signs
        are decisive (the supercritical design), else the jump's confirmation."""
        lower, upper = self._lower, self._upper
        a = self._zero_estimate()
        # the bracket holds the sign change if both ends' signs are right
        p_lower = 1.0 if lower.growth_rate is None else normal_cdf(-lower.growth_rate /
                                                                    lower.error)
        p_upper = 1.0 if upper.growth_rate is None else normal_cdf(upper.growth_rate /
                                                                    upper.error)
        decisive = all(p.growth_rate is None or abs(p.growth_rate) >= DECISIVE_SIGMAS * p.error
                       for p in (lower, upper))
        point = MeasuredBoundaryPoint(
            a=a, b=self._b, a_lower=min(lower.a, upper.a), a_upper=max(lower.a, upper.a),
            confidence_level=p_lower * p_upper, frequency=0.0, amplitude=amplitude,
            subcritical=subcritical, confirmed=decisive if confirmed is None else confirmed,
            strategy="pitchfork",
            probes=len(self._probes), sim_time=self._time - self._b_start)
        self.points.append(point)
        events.append(BoundaryFound(point))
        self._recover("next", events, past_fold=subcritical and self.config.recovery == "fold")

    def _give_up(self, reason: str, events: list[Event]) -> None:
        events.append(Progress(f"b={self._b:g}: no boundary point ({reason})"))
        self._recover("next", events)

    # -- rest and the next b -----------------------------------------------------------

    def _cut(self) -> GainsCommand:
        c = self.config
        self._enabled = False
        return GainsCommand(self._a if self._a is not None else c.a_start,
                            self._b if self._b is not None else 0.0, c.beta, c.gamma,
                            c.force_limit, False)

    def _recover(self, then: str, events: list[Event], past_fold: bool = False) -> None:
        """Cut the feedback (or, ``past_fold``, move ``a`` short of the fold of the
        subcritical branch); once at rest, ``then``: 'bisect' (next probe), 'back' (a
        step back from an unstable start) or 'next' (b)."""
        c = self.config
        if past_fold:
            onset = self.points[-1].a
            events.append(self._command(onset - c.direction * c.recovery_margin * abs(onset)))
        else:
            events.append(self._cut())
        self._after_rest = then
        self._rest_since = self._recovery_start = None
        self._enter("recovering", f"back to rest (|w| < {self.config.rest_amplitude:g})",
                    events)

    def _rest(self, w: float, events: list[Event]) -> None:
        c = self.config
        if self._recovery_start is None:
            self._recovery_start = self._time
        if self._enabled and not abs(w) < c.amplitude_limit:
            events.append(self._cut())
            events.append(Progress(f"|w| = {abs(w):.3g} reached the limit while recovering "
                                   f"short of the fold: feedback cut"))
        if not abs(w) < c.rest_amplitude:  # NaN is not rest
            self._rest_since = None
            if self._enabled and self._time - self._recovery_start > c.recovery_timeout:
                events.append(self._cut())
                events.append(Progress(
                    f"not at rest {c.recovery_timeout:g} time units after moving to "
                    f"a={self._a:.6g} (the fold lies further out): feedback cut"))
                self._recovery_start = self._time
            elif self._time - self._recovery_start > c.recovery_timeout:
                self._enter("aborted", f"the plant did not come to rest within "
                            f"{c.recovery_timeout:g} time units", events)
            return
        if self._rest_since is None:
            self._rest_since = self._time
        if self._time - self._rest_since < max(c.settle, REST_WINDOW):
            return
        events.append(Progress(f"at rest after {self._time - self._recovery_start:.3g} "
                               f"time units of recovery"))
        if self._after_rest == "bisect":
            self._enter("bisecting", f"b={self._b:g}: bisecting again", events)
            self._begin_probe(self._next_a(), events)
        elif self._after_rest == "back":
            self._enter("approaching", f"b={self._b:g}: approaching again", events)
            self._begin_probe(self._upper.a - c.a_step, events)
        else:
            self._next_b(events)

    def _on_limit(self, w: float, events: list[Event]) -> None:
        c = self.config
        message = f"|w| = {abs(w):.3g} reached the limit {c.amplitude_limit:g}: feedback cut"
        events.append(Progress(message))
        if c.on_limit == "abort":
            events.append(self._cut())
            self._enter("aborted", message, events)
            return
        self._recover("limit", events)

    def _next_b(self, events: list[Event]) -> list[Event]:
        if self._after_rest == "limit":  # the b that hit the limit is given up
            self._after_rest = ""
        if not self._queue:
            self._enter("done", f"sweep finished: {len(self.points)} boundary points", events)
            return events
        c = self.config
        self._b = self._queue.pop(0)
        self._b_start = self._time if self._time is not None else 0.0
        self._probes, self._lower, self._upper, self._kept_side = [], None, None, 0
        self._kick_peak = None
        self._enter("approaching", f"b={self._b:g}: approaching the divergence from "
                    f"a={c.a_start:.6g} (pitchfork)", events)
        self._begin_probe(c.a_start, events)
        return events

    def _enter(self, phase: str, message: str, events: list[Event]) -> None:
        self.phase = phase
        events.append(PhaseChange(phase, message))

