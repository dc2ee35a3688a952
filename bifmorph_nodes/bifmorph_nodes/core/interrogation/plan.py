"""A plan of (station, b) entries run as one sweep per station (issue 15), ROS-free.

The plan is a list of entries, each a collocated sensor/actuator station, a
slope gain ``b`` and the kind of boundary to find there. Consecutive entries
at one station and of one kind form a *leg*, swept over the leg's ``b``
values (strictly increasing, as a sweep's) by a
:class:`.scheduler.SweepScheduler` (Hopf: a complex pair crosses) or a
:class:`.pitchfork.PitchforkSweep` (pitchfork: a real mode's growth rate
changes sign). Between two legs the panel is brought to rest and
the loop moved:

1. the leg's sweep ends ``done``: its last recovery cut the feedback and
   waited until ``|w|`` rested (its rule, the noise floor included);
2. *moving*: the feedback stays cut and the gains name the next station
   (:class:`StationGains`), so the controller answers with zero force there
   and the plant moves its pair (``LAW_MOVING``); the force stays zero, so the
   panel stays at rest;
3. the first sample read at the new station starts the next leg's sweep.

A leg at :data:`..loop.controller.SAMPLE_STATION` (a plan without stations:
the paper's run) starts at once, wherever the plant is, with the very events a
bare sweep gives. Every gains event goes out as :class:`StationGains` (the
leg's station) and every point as :class:`StationBoundaryFound` (its station
and kind).
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from ..loop.controller import SAMPLE_STATION, same_station
from ..validation import (
    ParameterError,
    require_choice,
    require_range,
    require_real,
    require_sorted_finite,
)
from .config import SweepConfig
from .events import BoundaryFound, Event, GainsCommand, MeasuredBoundaryPoint, PhaseChange
from .pitchfork import KIND_PITCHFORK, PitchforkSweep
from .scheduler import SweepScheduler

#: Kind of the boundary points the flutter sweep locates: a complex pair crossing.
KIND_HOPF = "hopf"
#: The sweep of each kind of boundary.
SWEEPS = {KIND_HOPF: SweepScheduler, KIND_PITCHFORK: PitchforkSweep}
#: Phases of a plan: a sweep's (:data:`.config.PHASES`) plus the move between legs.
MOVING = "moving"


@dataclass(frozen=True)
class Leg:
    """Consecutive plan entries at one station, of one kind: the station, their ``b``
    values and the kind of boundary (a key of :data:`SWEEPS`)."""

    station: float
    b_values: tuple[float, ...]
    kind: str = KIND_HOPF

    def __post_init__(self):
        require_choice("kind", self.kind, tuple(SWEEPS))
        name = "b_values"
        if self.station != SAMPLE_STATION:
            require_range("station", self.station, 0.0, 1.0, low_open=True, high_open=True)
            name = f"b_values at station x={self.station:g}"
        values = require_sorted_finite(name, self.b_values)
        object.__setattr__(self, "b_values", values)


def plan_legs(b_values, stations=(), kinds=()) -> tuple[Leg, ...]:
    """The legs of the plan whose entry ``i`` is ``(stations[i], b_values[i], kinds[i])``.

    Parameters
    ----------
    b_values : sequence of float
        The ``b`` of every entry.
    stations : sequence of float
        The station of every entry (x in (0, 1)), as many as ``b_values``; empty:
        every entry at :data:`SAMPLE_STATION` (wherever the plant is).
    kinds : sequence of str
        The kind of every entry (``'hopf'`` or ``'pitchfork'``), as many as
        ``b_values``, or one for all; empty: every entry Hopf.

    Raises
    ------
    ParameterError
        If the lengths differ, a station lies outside (0, 1), a kind is unknown,
        or the ``b`` values of one leg are not strictly increasing (each named).
    """
    b_values = [require_real(f"b_values[{i}]", b) for i, b in enumerate(b_values)]
    if not b_values:
        raise ParameterError("b_values must not be empty")
    stations = list(stations) or [SAMPLE_STATION] * len(b_values)
    if len(stations) != len(b_values):
        raise ParameterError(
            f"stations must give one station per b value (or none), got {len(stations)} "
            f"stations for {len(b_values)} b values")
    kinds = list(kinds) or [KIND_HOPF]
    kinds = kinds * len(b_values) if len(kinds) == 1 else kinds
    if len(kinds) != len(b_values):
        raise ParameterError(
            f"kinds must give one kind per b value (or one for all), got {len(kinds)} "
            f"kinds for {len(b_values)} b values")
    legs: list[tuple[float, str, list[float]]] = []
    for i, (station, b, kind) in enumerate(zip(stations, b_values, kinds, strict=True)):
        station = require_real(f"stations[{i}]", station)
        kind = require_choice(f"kinds[{i}]", kind, tuple(SWEEPS))
        if legs and same_station(legs[-1][0], station) and legs[-1][1] == kind:
            legs[-1][2].append(b)
        else:
            legs.append((station, kind, [b]))
    return tuple(Leg(station, tuple(values), kind) for station, kind, values in legs)


@dataclass(frozen=True)
class StationGains:
    """A sweep's gains, for the loop at ``station`` (``SAMPLE_STATION``: wherever it is)."""

    command: GainsCommand
    station: float


@dataclass(frozen=True)
class StationBoundaryFound:
    """A boundary point, with the station it was measured at and its kind."""

    point: MeasuredBoundaryPoint
    station: float
    kind: str


class PlanRunner:
    """Runs the legs of a plan, one sweep of the leg's kind each (see the module notes).

    Parameters
    ----------
    legs : sequence of Leg
        From :func:`plan_legs`.
    config_for : callable
        ``config_for(leg) -> SweepConfig``: the sweep's configuration for a leg
        (its ``b_values`` are the leg's; a pitchfork leg's ``a_step`` points
        towards the divergence and its ``beta`` is not negative).

    Call :meth:`start`, then :meth:`on_sample` for every sample; act on the events.
    """

    def __init__(self, legs, config_for: Callable[[Leg], SweepConfig]):
        self.legs = tuple(legs)
        if not self.legs or not all(isinstance(leg, Leg) for leg in self.legs):
            raise ParameterError(f"legs must be a non-empty sequence of Leg, got {legs!r}")
        self._config_for = config_for
        self.points: list[StationBoundaryFound] = []
        self._leg = 0
        self.scheduler = SWEEPS[self.legs[0].kind](config_for(self.legs[0]))
        self._moving = False

    @property
    def leg(self) -> Leg:
        """The leg being swept (or moved to)."""
        return self.legs[self._leg]

    @property
    def phase(self) -> str:
        """The current leg's sweep phase, :data:`MOVING` between legs; ``done`` at the end."""
        return MOVING if self._moving else self.scheduler.phase

    @property
    def entry_index(self) -> int:
        """Index in the whole plan of the entry being swept (0 before the first ``b``)."""
        before = sum(len(leg.b_values) for leg in self.legs[:self._leg])
        b = self.scheduler.status().b
        values = self.leg.b_values
        return before + (values.index(b) if b in values else 0)

    @property
    def entry_count(self) -> int:
        """Entries of the whole plan."""
        return sum(len(leg.b_values) for leg in self.legs)

    def start(self) -> list[Event]:
        """Begin the plan at its first leg (points found before are kept)."""
        self._leg = 0
        return self._begin_leg([])

    def stop(self) -> list[Event]:
        """Abort now: cut the feedback (the sweep's :meth:`SweepScheduler.stop`)."""
        if self._moving:  # the feedback is cut already; nothing is left to run
            self._moving = False
        return self._tagged(self.scheduler.stop())

    def restart_current(self) -> list[Event]:
        """The current ``b`` again after a plant fault (:meth:`SweepScheduler.restart_current`)."""
        return [] if self._moving else self._tagged(self.scheduler.restart_current())

    def on_sample(self, step: int, sim_time: float, displacement: float, slope: float,
                  station: float) -> list[Event]:
        """Feed one sample read at ``station``; returns the events it causes."""
        if self._moving:
            if not same_station(station, self.leg.station):
                return []  # answered before the move took effect
            self._moving = False
            return self._tagged(self.scheduler.start())
        events = self._tagged(self.scheduler.on_sample(step, sim_time, displacement, slope))
        if self.scheduler.phase == "done" and self._leg + 1 < len(self.legs):
            self._leg += 1
            self._begin_leg(events)
        return events

    def _begin_leg(self, events: list[Event]) -> list[Event]:
        leg = self.leg
        self.scheduler = SWEEPS[leg.kind](self._config_for(leg))
        if leg.station == SAMPLE_STATION:
            events.extend(self._tagged(self.scheduler.start()))
            return events
        self._moving = True
        c = self.scheduler.config
        cut = GainsCommand(c.a_start, leg.b_values[0], c.beta, c.gamma, c.force_limit, False)
        events.append(StationGains(cut, leg.station))
        events.append(PhaseChange(MOVING, f"feedback cut, moving to station x={leg.station:g} "
                                  f"for b = {list(leg.b_values)}"))
        return events

    def _tagged(self, events) -> list[Event]:
        leg = self.leg
        tagged: list[Event] = []
        for event in events:
            if isinstance(event, GainsCommand):
                event = StationGains(event, leg.station)
            elif isinstance(event, BoundaryFound):
                event = StationBoundaryFound(event.point, leg.station, leg.kind)
                self.points.append(event)
            tagged.append(event)
        return tagged
