"""What the sweep answers with: gains, phase changes, boundary points, progress, status."""
from __future__ import annotations

from dataclasses import dataclass

from ..loop.feedback import FeedbackLaw


@dataclass(frozen=True)
class GainsCommand:
    """Gains for the controller, with an optional kick of ``kick_samples`` samples."""

    a: float
    b: float
    beta: float
    gamma: float
    force_limit: float
    enabled: bool
    kick_force: float = 0.0
    kick_samples: int = 0

    def law(self) -> FeedbackLaw:
        """The feedback law these gains describe."""
        return FeedbackLaw(self.a, self.b, self.beta, self.gamma, self.force_limit)


@dataclass(frozen=True)
class PhaseChange:
    """The scheduler entered ``phase`` (one of :data:`PHASES`)."""

    phase: str
    message: str


@dataclass(frozen=True)
class MeasuredBoundaryPoint:
    """A boundary point located by a sweep.

    Attributes
    ----------
    a, b : float
        The onset: for ``'margin'`` the zero of the growth rate interpolated
        in the final bracket; for ``'ramp'`` the level at which the jump was seen.
    a_lower, a_upper : float
        Bracket of the onset (``a_lower <= a_upper``).
    confidence_level : float
        Probability that the bracket holds the onset, from the growth rates
        at its ends and their errors; NaN for the ramp (whose bracket is
        biased by slow passage, not random).
    frequency : float
        Frequency of the critical mode at the onset (rad per time unit).
    amplitude : float
        Peak ``|w|`` of the limit cycle after the onset (the jump), or of the
        last confirmation probe when there was no jump.
    subcritical : bool
        True when a jump to a large limit cycle was observed.
    confirmed : bool
        True when the confirmation agreed with the bracket.
    strategy : str
    probes : int
        Dwell probes (or ramp levels) used.
    sim_time : float
        Simulated time from the start of this ``b`` to the point (recovery excluded).
    """

    a: float
    b: float
    a_lower: float
    a_upper: float
    confidence_level: float
    frequency: float
    amplitude: float
    subcritical: bool
    confirmed: bool
    strategy: str
    probes: int
    sim_time: float


@dataclass(frozen=True)
class BoundaryFound:
    """A new boundary point."""

    point: MeasuredBoundaryPoint


@dataclass(frozen=True)
class Progress:
    """A line for the node's log."""

    message: str


Event = GainsCommand | PhaseChange | BoundaryFound | Progress


@dataclass(frozen=True)
class SweepStatus:
    """A snapshot of the scheduler (:meth:`SweepScheduler.status`)."""

    phase: str
    a: float | None
    b: float | None
    bracket: tuple[float | None, float | None]
    predicted_a: float | None
    growth_rate: float | None
    frequencies: tuple[float, ...]
    probes: int
    points: int
    sim_time: float | None


class StatusMixin:
    """The :class:`SweepStatus` of a sweep state machine (the flutter and the pitchfork
    sweep): its ``phase``, gains ``_a``, ``_b``, bracket ends ``_lower``, ``_upper``,
    ``_probes`` (the last one's ``growth_rate``), ``points``, ``_time`` and ``_b_start``."""

    def _status(self, *, predicted_a: float | None, frequencies: tuple[float, ...],
                probes: int) -> SweepStatus:
        last = self._probes[-1] if self._probes else None
        return SweepStatus(
            phase=self.phase, a=self._a, b=self._b,
            bracket=(self._lower.a if self._lower else None,
                     self._upper.a if self._upper else None),
            predicted_a=predicted_a, growth_rate=last.growth_rate if last else None,
            frequencies=frequencies, probes=probes, points=len(self.points),
            sim_time=None if self._b_start is None or self._time is None
            else self._time - self._b_start)
