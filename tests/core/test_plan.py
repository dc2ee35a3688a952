"""The interrogation plan: (station, b) entries run as one sweep per station.

The legs are the runs of consecutive entries at one station; between two legs
the feedback is cut and the gains name the next station, and that leg's sweep
starts on the first sample read there. A plan without stations gives the very
events of a bare sweep.
"""
from __future__ import annotations

import pytest

from bifmorph_nodes.core.interrogation import GainsCommand, SweepConfig, SweepScheduler
from bifmorph_nodes.core.interrogation.plan import (
    MOVING,
    Leg,
    PlanRunner,
    StationGains,
    plan_legs,
)
from bifmorph_nodes.core.loop.controller import SAMPLE_STATION
from bifmorph_nodes.core.validation import ParameterError

H = 0.001


def runner(legs) -> PlanRunner:
    return PlanRunner(legs, lambda leg: SweepConfig(b_values=leg.b_values))


def test_consecutive_entries_at_one_station_are_one_leg():
    legs = plan_legs([-2.0, 2.0, 0.0, -2.0], [0.25, 0.25, 0.5, 0.25])
    assert legs == (Leg(0.25, (-2.0, 2.0)), Leg(0.5, (0.0,)), Leg(0.25, (-2.0,)))
    assert plan_legs([-2.0, 2.0]) == (Leg(SAMPLE_STATION, (-2.0, 2.0)),)


@pytest.mark.parametrize(("b_values", "stations", "message"), [
    ([0.0, 1.0], [0.5], "stations must give one station per b value .or none., got 1 "
                        "stations for 2 b values"),
    ([1.0, 0.0], [0.5, 0.5], "b_values at station x=0.5 must be strictly increasing"),
    ([0.0], [1.5], r"station must lie in \(0, 1\), got 1.5"),
    ([], [], "b_values must not be empty"),
])
def test_a_bad_plan_is_refused_by_name(b_values, stations, message):
    with pytest.raises(ParameterError, match=message):
        plan_legs(b_values, stations)


def test_without_stations_the_plan_gives_the_bare_sweeps_events():
    plan = runner(plan_legs([0.0]))
    events = plan.start()
    bare = SweepScheduler(SweepConfig(b_values=(0.0,))).start()
    assert [e.command if isinstance(e, StationGains) else e for e in events] == bare
    assert all(e.station == SAMPLE_STATION for e in events if isinstance(e, StationGains))
    assert plan.phase == "approaching"


def test_between_legs_the_feedback_is_cut_and_the_next_station_named():
    plan = runner(plan_legs([0.0, 0.0], [0.5, 0.75]))
    first = plan.start()
    cut = next(e for e in first if isinstance(e, StationGains))
    assert (cut.station, cut.command.enabled, plan.phase) == (0.5, False, MOVING)
    assert plan.on_sample(0, 0.0, 0.0, 0.0, station=0.25) == []  # not there yet
    started = plan.on_sample(1, H, 0.0, 0.0, station=0.5)
    gains = [e for e in started if isinstance(e, StationGains)]
    assert gains and all(g.station == 0.5 and g.command.enabled for g in gains)
    assert plan.phase == "approaching" and plan.entry_index == 0
    plan.scheduler.phase = "done"  # the first leg's sweep ends (its last recovery at rest)
    moved = plan.on_sample(2, 2 * H, 0.0, 0.0, station=0.5)
    cut = next(e for e in moved if isinstance(e, StationGains))
    assert (cut.station, cut.command.enabled, plan.phase) == (0.75, False, MOVING)
    assert isinstance(cut.command, GainsCommand) and plan.entry_index == 1
    started = plan.on_sample(3, 3 * H, 0.0, 0.0, station=0.75)
    assert any(isinstance(e, StationGains) and e.command.enabled and e.station == 0.75
               for e in started)
    assert plan.entry_count == 2
