"""Recovery: back to rest after a point or at the amplitude limit, before the next probe."""
from __future__ import annotations

from .config import NOISE_FLOOR_BLOCKS, NOISE_FLOOR_RATIO, NOMINAL_FREQUENCY
from .events import Event, GainsCommand, Progress


class RecoveryMixin:
    """Cut the feedback (or pass the fold) until the panel rests; act on the amplitude limit."""

    def _start_recovery(self, events: list[Event]) -> None:
        c = self.config
        if c.recovery == "cut" or self._onset is None:
            events.append(self._cut())
        else:
            a = self._onset - c.direction * c.recovery_margin * abs(self._onset)
            events.append(self._command(a, kick=False))
        self._enter("recovering", f"back to rest (|w| < {c.rest_amplitude:g})", events)
        self._reset_rest()

    def _reset_rest(self) -> None:
        self._recovery_start = self._time
        self._rest_peak, self._rest_count = 0.0, 0
        self._rest_peaks: list[float] = []
        self._after_rest = None
        # rest is judged on the peak |w| over blocks of one flutter period
        self._rest_block = self._block_samples(
            self._upper.frequency if self._upper else NOMINAL_FREQUENCY)

    def _begin_after_rest(self, a: float, events: list[Event]) -> None:
        """Recover, then resume the phase at a dwell at ``a`` (stepping back, residue)."""
        phase = self.phase
        self._start_recovery(events)
        self._after_rest = (a, phase)

    def _recover(self, w: float, events: list[Event]) -> None:
        c = self.config
        if self._recovery_start is None:  # entered before the first sample (restart_current)
            self._recovery_start = self._time
        self._rest_peak = max(self._rest_peak, abs(w))
        self._rest_count += 1
        if self._rest_count < self._rest_block:
            if self._time - self._recovery_start <= c.recovery_timeout:
                return
            if self._enabled:  # 'fold': the cycle survives, the fold lies further out
                events.append(self._cut())
                events.append(Progress(
                    f"still oscillating {c.recovery_timeout:g} time units after moving to "
                    f"a={self._a:.6g} (the fold lies further out): feedback cut"))
                self._recovery_start = self._time
                return
            self._enter("aborted", f"the plant did not come to rest within "
                        f"{c.recovery_timeout:g} time units", events)
            return
        peak, self._rest_peak, self._rest_count = self._rest_peak, 0.0, 0
        peaks = self._rest_peaks
        peaks.append(peak)
        # with sensor noise |w| never gets below rest_amplitude: once the feedback is
        # cut the free decay (e^(-tau/2), the aerodynamic damping) must still show over
        # NOISE_FLOOR_BLOCKS periods, so a peak that stopped falling is the noise floor
        n = NOISE_FLOOR_BLOCKS
        at_noise_floor = (not self._enabled and len(peaks) >= 2 * n
                          and max(peaks[-n:]) < c.jump_amplitude
                          and max(peaks[-n:]) >= NOISE_FLOOR_RATIO * max(peaks[-2 * n:-n]))
        if peak >= c.rest_amplitude and not at_noise_floor:
            return
        events.append(Progress(f"at rest after {self._time - self._recovery_start:.3g} "
                               f"time units of recovery"))
        if self._after_rest is not None:
            (a, phase), self._after_rest = self._after_rest, None
            self._enter(phase, f"b={self._b:g}: {phase} again from a={a:.6g}", events)
            self._begin_dwell(a, c.dwell, events)
            return
        self._next_b(events)

    def _cut(self) -> GainsCommand:
        c = self.config
        self._enabled = False
        return GainsCommand(self._a if self._a is not None else 0.0,
                            self._b if self._b is not None else 0.0,
                            c.beta, c.gamma, c.force_limit, False)

    def _on_limit(self, w: float, events: list[Event]) -> None:
        c = self.config
        if self.phase == "recovering" and not self._enabled:
            self._recover(w, events)  # already cut: the limit cycle is still decaying
            return
        events.append(self._cut())
        message = f"|w| = {abs(w):.3g} reached the limit {c.amplitude_limit:g}: feedback cut"
        events.append(Progress(message))
        if c.on_limit == "abort":
            self._enter("aborted", message, events)
            return
        self._enter("recovering", message + "; recovering, then the next b", events)
        self._reset_rest()
