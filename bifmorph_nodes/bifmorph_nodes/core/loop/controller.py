"""The controller's per-sample decision, independent of ROS.

For every sensor sample the controller answers with one force: the feedback
law (plus a probing kick while one is active), or zero when the feedback is
cut, when the sample is not finite, or when ``|w|`` exceeds the hard
displacement limit. Samples that are not newer than the last one answered
are not answered at all (out of order or duplicated). This is the second of
the two independent safety layers (the scheduler is the first, the plant's
trip the last): whatever the scheduler asks, the force is clamped and cut
here.

In lockstep the scheduler may also grant a *lease* (:meth:`FeedbackController.grant`):
samples from its bound on are not answered until the bound moves, so the
loop never runs past a step the scheduler has not cleared and every gains
change lands at the step it was scheduled for, whatever the load.

Stations (issue 15): every sample says at which collocated sensor/actuator
station it was read, and every answer says at which station its force acts.
Gains may name a station; a sample read at another one is answered with zero
force (:attr:`ForceSource.MOVING`) and the gains' station, which moves the
plant there, so a force computed from one station's sensor never drives
another station's actuator. Gains without a station (:data:`SAMPLE_STATION`)
close the loop wherever the samples come from.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

from ..validation import require_int, require_range, require_real
from .feedback import FeedbackLaw

#: Samples between the sample a gains decision is made on and the first one
#: the new gains answer (decided on k: from k + 1 + lead). In lockstep the
#: controller may run this far ahead of the scheduler's analysis; the lease is
#: renewed every half of it (one lease message per 30 samples), so a scheduler
#: lagging less than 30 samples (7.5 ms of a 4000 steps/s loop) never stalls it.
#: (The 1 % noise sweep of tests/faults ends without a point at leads 40, 80
#: and 100, with one at 0, 20 and 60: that sweep is fragile in the lead.)
DEFAULT_GAINS_LEAD = 60
#: Station of a sample that does not say (the paper's single station at x = 1/2;
#: what ``SensorSample.station_position`` of a bag from before stations means).
PAPER_STATION = 0.5
#: Gains' station meaning "the station of each sample" (``FeedbackGains.station_position``
#: unset; 0 is no position in (0, 1)).
SAMPLE_STATION = 0.0
#: Positions closer than this are the same station (x; the positions travel as
#: copies of the plant's ``stations``, so any real difference is far larger).
STATION_TOLERANCE = 1e-9


def same_station(x1: float, x2: float) -> bool:
    """Whether two station positions name the same station (:data:`STATION_TOLERANCE`)."""
    return abs(x1 - x2) <= STATION_TOLERANCE


class ForceSource(IntEnum):
    """How a force was produced (values match ``ActuatorCommand.LAW_*``)."""

    FEEDBACK = 0
    CUT = 1
    REJECTED_INPUT = 2
    KICK = 3
    MOVING = 4


@dataclass(frozen=True)
class ForceCommand:
    """The controller's answer to sample ``step``."""

    step: int
    force: float
    requested_force: float
    saturated: bool
    source: ForceSource
    law: FeedbackLaw
    gains_sequence: int
    station: float = PAPER_STATION


class FeedbackController:
    """Feedback law with kick, cut, non-finite rejection and a hard limit.

    Parameters
    ----------
    law : FeedbackLaw
        Initial gains and saturation.
    enabled : bool
        Whether the feedback starts closed.
    displacement_limit : float
        Hard limit on ``|w|`` at the sensor; above it the force is zero.
    """

    def __init__(self, law: FeedbackLaw, *, enabled: bool = True,
                 displacement_limit: float = math.inf):
        self.law = law
        self.enabled = bool(enabled)
        self.displacement_limit = require_range("displacement_limit", displacement_limit,
                                                0.0, math.inf, low_open=True, finite=False)
        self.gains_sequence = 0
        self.station = SAMPLE_STATION
        self._kick_force = 0.0
        self._kick_left = 0
        self._last_step = -1
        self._last_command: ForceCommand | None = None
        self._pending: list[tuple[int, tuple]] = []  # (from_step, gains) in arrival order
        self.received_sequence = 0  # the newest gains sequence received (pending or not)
        self._answer_before: int | None = None  # lease bound; None: no lease
        self._lease_sequence = 0
        self.late_gains = 0
        self.rejected_samples = 0
        self.stale_samples = 0
        self.limit_cuts = 0

    def set_gains(self, law: FeedbackLaw, *, enabled: bool, sequence: int,
                  kick_force: float = 0.0, kick_samples: int = 0, from_step: int = 0,
                  station: float = SAMPLE_STATION) -> None:
        """Switch to new gains from sample ``from_step`` on (at once if already past).

        Scheduling the switch at a sample, rather than on arrival, keeps a
        lockstep run deterministic: the sample at which the gains change
        does not depend on transport delay or load. A kick lasts
        ``kick_samples`` answered samples from the switch. Gains still waiting
        for their step stay queued (each takes over at its own step) unless
        these newer ones start no later. ``station``: the x to close the loop
        at (in (0, 1)), or :data:`SAMPLE_STATION` for the station of each sample.

        Raises
        ------
        ParameterError
            If a value is out of range (``station`` neither 0 nor in (0, 1)).
        """
        if station != SAMPLE_STATION:
            require_range("station", station, 0.0, 1.0, low_open=True, high_open=True)
        pending = (law, bool(enabled), require_int("sequence", sequence, minimum=0),
                   require_real("kick_force", kick_force),
                   require_int("kick_samples", kick_samples, minimum=0), float(station))
        from_step = require_int("from_step", from_step, minimum=0)
        self.received_sequence = pending[2]
        if from_step <= self._last_step + 1:
            if from_step and from_step <= self._last_step:
                self.late_gains += 1
            self._pending.clear()  # the newest gains supersede any still waiting
            self._switch(*pending)
        else:
            # gains scheduled at or after this step are superseded by the newer ones
            self._pending = [p for p in self._pending if p[0] < from_step]
            self._pending.append((from_step, pending))

    def _switch(self, law, enabled, sequence, kick_force, kick_samples, station) -> None:
        self.law, self.enabled, self.gains_sequence = law, enabled, sequence
        self.station = station
        self._kick_force, self._kick_left = kick_force, kick_samples

    def grant(self, answer_before: int, gains_sequence: int) -> None:
        """Lease: answer samples before step ``answer_before`` once gains ``gains_sequence``
        (or newer) have arrived.

        The scheduler grants it after deciding on sample ``answer_before - 1 - lead``;
        the sequence closes the race between the gains and the lease, which may
        travel on different topics.
        """
        self._answer_before = require_int("answer_before", answer_before, minimum=0)
        self._lease_sequence = require_int("gains_sequence", gains_sequence, minimum=0)

    def end_lease(self) -> None:
        """Answer every sample again (the scheduler that granted the lease is gone)."""
        self._answer_before = None

    @property
    def leased(self) -> bool:
        """Whether a lease bounds the samples answered."""
        return self._answer_before is not None

    def may_answer(self, step: int) -> bool:
        """Whether the lease (if any) lets sample ``step`` be answered now."""
        return self._answer_before is None or (
            step < self._answer_before and self.received_sequence >= self._lease_sequence)

    def answer(self, step: int, y1: float, y2: float, *,
               station: float = PAPER_STATION) -> ForceCommand | None:
        """The force for sample ``step`` with outputs ``(y1, y2)`` read at ``station``;
        None if stale.

        A sample repeated with the step just answered gets the same answer again
        (the plant repeats a sample whose answer it may have missed).
        """
        if step == self._last_step and self._last_command is not None:
            return self._last_command
        if step <= self._last_step:
            self.stale_samples += 1
            return None
        self._last_step = step
        self._last_command = command = self._decide(step, y1, y2, station)
        return command

    def _decide(self, step: int, y1: float, y2: float, station: float) -> ForceCommand:
        while self._pending and step >= self._pending[0][0]:
            self._switch(*self._pending.pop(0)[1])
        if self.station != SAMPLE_STATION and not same_station(self.station, station):
            return self._zero(step, ForceSource.MOVING, self.station)
        if not (math.isfinite(y1) and math.isfinite(y2)):
            self.rejected_samples += 1
            return self._zero(step, ForceSource.REJECTED_INPUT, station)
        if abs(y1) > self.displacement_limit:
            self.limit_cuts += 1
            return self._zero(step, ForceSource.CUT, station)
        if not self.enabled:
            return self._zero(step, ForceSource.CUT, station)
        requested = self.law.requested_force(y1, y2)
        source = ForceSource.FEEDBACK
        if self._kick_left > 0:
            self._kick_left -= 1
            requested += self._kick_force
            source = ForceSource.KICK
        limit = self.law.force_limit
        saturated = abs(requested) > limit
        force = math.copysign(limit, requested) if saturated else requested
        return ForceCommand(step, force, requested, saturated, source, self.law,
                            self.gains_sequence, station)

    def _zero(self, step: int, source: ForceSource, station: float) -> ForceCommand:
        return ForceCommand(step, 0.0, 0.0, False, source, self.law, self.gains_sequence,
                            station)
