"""Drive a sweep against a simulated sampled loop with the node set's lockstep semantics."""
from __future__ import annotations

from ..loop.controller import DEFAULT_GAINS_LEAD
from ..validation import require_int, require_positive
from .events import Event, GainsCommand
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
    require_positive("max_time", max_time)
    require_int("gains_lead", gains_lead, minimum=0)
    log: list[Event] = []
    start_step = simulation.step_count
    # decided on the first sample, as by the node's autostart
    scheduled = [(start_step + 1 + gains_lead, scheduler.start(b_values))]
    log.extend(scheduled[0][1])
    active_from = start_step + 1 + gains_lead
    end = simulation.time + max_time
    while True:
        step = simulation.step_count
        y1, y2 = simulation.read()
        while scheduled and scheduled[0][0] <= step:
            for event in scheduled.pop(0)[1]:
                if isinstance(event, GainsCommand):
                    simulation.set_gains(event.law(), enabled=event.enabled,
                                         kick_force=event.kick_force,
                                         kick_samples=event.kick_samples)
        events = []
        if step >= active_from or abs(y1) >= scheduler.config.amplitude_limit:
            events = scheduler.on_sample(step, simulation.time, y1, y2)
        log.extend(events)
        if any(isinstance(event, GainsCommand) for event in events):
            active_from = step + 1 + gains_lead
            scheduled.append((active_from, events))
        if scheduler.phase in ("done", "aborted") or simulation.time >= end:
            return log
        simulation.advance(y1, y2)
