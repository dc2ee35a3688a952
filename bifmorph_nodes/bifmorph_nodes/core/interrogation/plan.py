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

import math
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
from .config import DEFAULT_KICK_DURATION, SweepConfig, sampled_sweep_config
from .events import BoundaryFound, Event, GainsCommand, MeasuredBoundaryPoint, PhaseChange
from .pitchfork import KIND_PITCHFORK, PitchforkSweep
from .scheduler import SweepScheduler

#: Kind of the boundary points the flutter sweep locates: a complex pair crossing.
KIND_HOPF = "hopf"
#: The sweep of each kind of boundary.
SWEEPS = {KIND_HOPF: SweepScheduler, KIND_PITCHFORK: PitchforkSweep}
#: Phases of a plan: a sweep's (:data:`.config.PHASES`) plus the move between legs.
MOVING = "moving"
#: An entry with an expected ``a*`` (the planner's healthy prediction) starts its approach
#: this fraction of ``a*`` from zero: 30 % loss on the station's node moves a pitchfork by
#: about -27 % (10 % by -9.1 %, issue 15), so the start stays on the stable side; a larger
#: shift (up to -45 % at b = 10) makes the pitchfork sweep step back from it.
EXPECTED_START_FRACTION = 0.6
#: ... and steps by this fraction of ``a*``: 8 probes from the start to the healthy ``a*``.
EXPECTED_STEP_FRACTION = 0.05
#: Probes allowed to such an entry: the approach (at most 8 to the healthy a*, 16 to
#: 1.4 a*) and the bisection of one step (log2(0.05 / 2.5e-4) ~ 8 halvings).
EXPECTED_MAX_PROBES = 32
#: Pitchfork entries start here and step up: below the divergence of both measured
#: stations (b = 0: +30.42 at x = 1/2, +57.45 at x = 1/4, NOTES.md).
PITCHFORK_A_START = 20.0
PITCHFORK_A_STEP = 4.0
#: Near a divergence the static mode is soft: the flutter sweep's kick (1) pushes
#: |w| at x = 1/4 to 0.012 at 0.1 % past a*, where the stretching already bends the
#: response (fitted growth rate -0.034 for the exact +0.065); a kick of 0.1 stays
#: linear (+0.064) at 0.1 % past a*, but just past a* (supercritical: the new equilibria
#: are |w| = 0.0097 sqrt(a - a*)) its response of |w| ~ 3e-3 settles onto one and reads
#: stable: with 10 % loss at x = 1/4 and a tolerance of 2.5e-4 the bracket missed a* by
#: 0.04 %. A kick of 0.02 (|w| ~ 1.5e-3, over 20 times the 0.1 % sensor noise) kept every
#: bracket on a* (healthy and damaged, tolerances 1e-3 and 2.5e-4; within 2.2e-5).
PITCHFORK_KICK_FORCE = 0.02
#: Pitchfork entries count |w| below this as rest (the flutter sweep's 1e-3 is too
#: much): near a* the critical mode barely decays, so what the panel still carries at
#: "rest" is the next probe's amplitude, and on the stiffening branch a probe of
#: amplitude |w| reads the zero of its growth rate (|w| / k)^2 past a* (k: the branch's
#: |w| = k sqrt(a - a*), ~0.05). Measured, a damage that brought a station's a* down to
#: 0.955 (27.7 % at x = 0.354, station 0.35, b = 10): the point was 0.26 % high at 1e-3
#: (probes of |w| ~ 2-3e-3 whatever the kick), 0.010 % at 3e-4 (7 % more simulated
#: time), exact at 1e-4 (26 % more); 3e-4 stays 4.7 sd of 0.1 % sensor noise (6.4e-5).
PITCHFORK_REST_AMPLITUDE = 3e-4


@dataclass(frozen=True)
class Leg:
    """Consecutive plan entries at one station, of one kind: the station, their ``b``
    values and the kind of boundary (a key of :data:`SWEEPS`)."""

    station: float
    b_values: tuple[float, ...]
    kind: str = KIND_HOPF
    #: The sweep's relative tolerance for this leg (None: the configured one).
    tolerance: float | None = None
    #: Expected ``a*`` of the leg's single entry (None: the kind's configured approach).
    expected_a: float | None = None

    def __post_init__(self):
        require_choice("kind", self.kind, tuple(SWEEPS))
        if self.tolerance is not None:
            require_range("tolerance", self.tolerance, 0.0, 0.5, low_open=True)
        if self.expected_a is not None:
            require_real("expected_a", self.expected_a)
            if self.expected_a == 0.0 or len(self.b_values) != 1:
                raise ParameterError(f"expected_a must be non-zero and name one entry, got "
                                     f"{self.expected_a!r} for b = {list(self.b_values)}")
        name = "b_values"
        if self.station != SAMPLE_STATION:
            require_range("station", self.station, 0.0, 1.0, low_open=True, high_open=True)
            name = f"b_values at station x={self.station:g}"
        values = require_sorted_finite(name, self.b_values)
        object.__setattr__(self, "b_values", values)


def plan_legs(b_values, stations=(), kinds=(), tolerances=(), expected_a=()) -> tuple[Leg, ...]:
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
    tolerances : sequence of float
        The sweep tolerance of every entry (or one for all); empty or 0: the
        configured one. Entries of one leg share it.
    expected_a : sequence of float
        The expected ``a*`` of every entry (the planner's healthy prediction); empty
        or 0: none. An entry with one is a leg of its own, approached from
        :data:`EXPECTED_START_FRACTION` of it in steps of :data:`EXPECTED_STEP_FRACTION`
        (:func:`expected_approach`).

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
    tolerances = _per_entry("tolerances", tolerances, len(b_values))
    expected_a = _per_entry("expected_a", expected_a, len(b_values))
    legs: list[tuple[float, str, float | None, float | None, list[float]]] = []
    for i, (station, b, kind) in enumerate(zip(stations, b_values, kinds, strict=True)):
        station = require_real(f"stations[{i}]", station)
        kind = require_choice(f"kinds[{i}]", kind, tuple(SWEEPS))
        key = (kind, tolerances[i], expected_a[i])
        if (legs and same_station(legs[-1][0], station) and legs[-1][1:4] == key
                and expected_a[i] is None):
            legs[-1][4].append(b)
        else:
            legs.append((station, *key, [b]))
    return tuple(Leg(station, tuple(values), kind, tolerance, expected)
                 for station, kind, tolerance, expected, values in legs)


def _per_entry(name: str, values, count: int) -> list[float | None]:
    """One optional value per entry (0 or none given: None) from ``values``."""
    values = [require_real(f"{name}[{i}]", v) for i, v in enumerate(values)]
    if len(values) == 1:
        values = values * count
    if values and len(values) != count:
        raise ParameterError(f"{name} must give one value per b value (or one for all, or "
                             f"none), got {len(values)} for {count} b values")
    return [v or None for v in values] or [None] * count


def expected_approach(expected_a: float) -> tuple[float, float]:
    """``(a_start, a_step)`` of a sweep towards an expected ``a*`` (its sign the direction)."""
    return EXPECTED_START_FRACTION * expected_a, EXPECTED_STEP_FRACTION * expected_a


def leg_config(leg: Leg, period: float, *, kick_duration: float = DEFAULT_KICK_DURATION,
               pitchfork_a_start: float = PITCHFORK_A_START,
               pitchfork_a_step: float = PITCHFORK_A_STEP,
               pitchfork_kick_force: float = PITCHFORK_KICK_FORCE,
               pitchfork_rest_amplitude: float = PITCHFORK_REST_AMPLITUDE,
               pitchfork_beta: float = 0.0, pitchfork_gamma: float = 0.0,
               **fields) -> SweepConfig:
    """The sweep's configuration for one leg of a plan, on a loop of control period ``period``.

    The scheduler node and ``bifmorph campaign`` both build every leg's sweep here.

    Parameters
    ----------
    leg : Leg
    period : float
        The plant's control period ``h`` (the kick is rounded to whole samples of it).
    kick_duration : float
        As :func:`.config.sampled_sweep_config`.
    pitchfork_a_start, pitchfork_a_step, pitchfork_kick_force, pitchfork_rest_amplitude : float
        A pitchfork leg's first ``a``, its step towards the divergence, its kick and the
        ``|w|`` that counts as rest (:data:`PITCHFORK_REST_AMPLITUDE`).
    pitchfork_beta, pitchfork_gamma : float
        A pitchfork leg's nonlinear design: 0, 0 sweeps it with linear feedback (the
        supercritical design); ``beta w^3 - gamma w^5`` with ``beta`` of the sign of
        ``pitchfork_a_step`` and ``gamma > 0`` is the subcritical one
        (:func:`.pitchfork_jump.subcritical_design`).
    **fields
        Other :class:`.config.SweepConfig` fields (the configured sweep); a leg's
        kind, expected ``a*`` (:func:`expected_approach`, at least
        :data:`EXPECTED_MAX_PROBES` probes) and tolerance override them, and its
        ``b`` values replace theirs.

    Returns
    -------
    SweepConfig
    """
    defaults = SweepConfig()
    ramp_step = fields.get("ramp_step", defaults.ramp_step)
    changes = {}
    if leg.kind == KIND_PITCHFORK:
        changes.update(a_start=pitchfork_a_start, a_step=pitchfork_a_step,
                       ramp_step=math.copysign(ramp_step, pitchfork_a_step),
                       kick_force=pitchfork_kick_force, beta=pitchfork_beta,
                       gamma=pitchfork_gamma, rest_amplitude=pitchfork_rest_amplitude)
    if leg.expected_a is not None:
        a_start, a_step = expected_approach(leg.expected_a)
        changes.update(a_start=a_start, a_step=a_step, ramp_step=math.copysign(ramp_step, a_step),
                       max_probes=max(fields.get("max_probes", defaults.max_probes),
                                      EXPECTED_MAX_PROBES))
    if leg.tolerance is not None:
        changes["tolerance"] = leg.tolerance
    return sampled_sweep_config(period, kick_duration,
                                **{**fields, **changes, "b_values": leg.b_values})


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
        (:func:`leg_config`: its ``b_values`` are the leg's; a pitchfork leg's
        ``a_step`` points towards the divergence, its design linear or subcritical).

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
