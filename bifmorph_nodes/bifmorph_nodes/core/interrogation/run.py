"""Drive a sweep or a plan against a simulated sampled loop with the node set's lockstep
semantics."""
from __future__ import annotations

from ..loop.controller import DEFAULT_GAINS_LEAD
from ..validation import ParameterError, require_int, require_positive
from .events import Event, GainsCommand
from .plan import PlanRunner, StationGains
from .scheduler import SweepScheduler


def run_sweep(scheduler: SweepScheduler, simulation, *, max_time: float,
              b_values=None, gains_lead: int = DEFAULT_GAINS_LEAD) -> list[Event]:
    """Drive ``scheduler`` against a :class:`..loop.simulation.SampledLoopSimulation`.

    The same semantics as the node set in lockstep: each sample is shown to
    the scheduler before the controller answers it; gains decided on sample
    k answer the samples from k + 1 + ``gains_lead`` on, and the samples
    before that (answered with the old gains) are shown only if ``|w|``
    reaches the amplitude limit (the scheduler node's rule), so this path and
    the nodes give the same points.

    Parameters
    ----------
    scheduler : SweepScheduler
        Or anything with its interface (e.g. :class:`.pitchfork.PitchforkSweep`).
    simulation : SampledLoopSimulation
    max_time : float
        Simulated time after which the run stops even if the sweep has not finished.
    b_values : sequence of float, optional
        Passed to :meth:`SweepScheduler.start`.
    gains_lead : int
        Samples between a decision and the first sample its gains answer (the
        scheduler node's ``gains_lead``).

    Returns
    -------
    list of Event
        Every event, in order.
    """
    return _run_lockstep(
        lambda: scheduler.start(b_values),
        scheduler.on_sample, lambda: scheduler, simulation, max_time, gains_lead)


def run_plan(plan: PlanRunner, simulation, *, max_time: float,
             gains_lead: int = DEFAULT_GAINS_LEAD) -> list[Event]:
    """Drive a :class:`.plan.PlanRunner` against a station-aware simulated loop.

    The lockstep semantics of :func:`run_sweep`; each sample is shown with
    the station it was read at, every gains event closes the loop at its
    leg's station, and the simulation moves its sensor/actuator pair where
    the controller's answer names (the plant node's move,
    :meth:`..loop.simulation.SampledLoopSimulation.move_to_station`).

    Parameters
    ----------
    plan : PlanRunner
    simulation : SampledLoopSimulation
        Of a panel with a collocated pair (a plan with stations moves it).
    max_time : float
        Simulated time after which the run stops even if the plan has not finished.
    gains_lead : int
        As :func:`run_sweep`.

    Returns
    -------
    list of Event
        Every event, in order (gains as :class:`.plan.StationGains`, points as
        :class:`.plan.StationBoundaryFound`).
    """
    if not isinstance(plan, PlanRunner):
        raise ParameterError(f"plan must be a PlanRunner, got {type(plan).__name__}")
    return _run_lockstep(
        plan.start,
        lambda step, time, y1, y2: plan.on_sample(step, time, y1, y2, simulation.station),
        lambda: plan.scheduler, simulation, max_time, gains_lead, finished=lambda: plan.phase)


def _run_lockstep(start, on_sample, sweep, simulation, max_time: float, gains_lead: int,
                  finished=None) -> list[Event]:
    """The lockstep loop of :func:`run_sweep`: ``start() -> events``, ``on_sample(step,
    time, y1, y2) -> events``, ``sweep()`` the sweep whose amplitude limit
    applies, ``finished()`` the phase that ends the run at ``done`` or ``aborted``
    (default: the sweep's)."""
    require_positive("max_time", max_time)
    require_int("gains_lead", gains_lead, minimum=0)
    phase = finished or (lambda: sweep().phase)
    log: list[Event] = []
    start_step = simulation.step_count
    # decided on the first sample, as by the node's autostart
    scheduled = [(start_step + 1 + gains_lead, start())]
    log.extend(scheduled[0][1])
    active_from = start_step + 1 + gains_lead
    end = simulation.time + max_time
    while True:
        step = simulation.step_count
        y1, y2 = simulation.read()
        while scheduled and scheduled[0][0] <= step:
            for event in scheduled.pop(0)[1]:
                _apply_gains(simulation, event)
        events = []
        if step >= active_from or abs(y1) >= sweep().config.amplitude_limit:
            events = on_sample(step, simulation.time, y1, y2)
        log.extend(events)
        if any(isinstance(event, (GainsCommand, StationGains)) for event in events):
            active_from = step + 1 + gains_lead
            scheduled.append((active_from, events))
        if phase() in ("done", "aborted") or simulation.time >= end:
            return log
        simulation.advance(y1, y2)


def _apply_gains(simulation, event) -> None:
    """Set the gains an event carries (at its station for :class:`.plan.StationGains`)."""
    where = {}  # a bare sweep's gains: wherever the loop is (any loop with set_gains)
    if isinstance(event, StationGains):
        event, where = event.command, {"station": event.station}
    if isinstance(event, GainsCommand):
        simulation.set_gains(event.law(), enabled=event.enabled, kick_force=event.kick_force,
                             kick_samples=event.kick_samples, **where)
