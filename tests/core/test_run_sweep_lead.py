"""run_sweep applies gains like the node set in lockstep: decided on sample k, from k + 1 + lead.

A scripted scheduler and a recording loop stand in for the sweep and the
panel, so the steps at which gains switch and the samples the scheduler is
shown are exact counts (the scheduler node's rule: samples answered with the
old gains are shown only when ``|w|`` reaches the amplitude limit).
"""
from __future__ import annotations

from types import SimpleNamespace

import pytest

from bifmorph_nodes.core.interrogation import GainsCommand, run_sweep

LIMIT = 0.3


def gains(a: float) -> GainsCommand:
    return GainsCommand(a=a, b=0.0, beta=0.0, gamma=0.0, force_limit=10.0, enabled=True)


class ScriptedScheduler:
    """Commands gains at start and on the samples of ``script``; done at ``end``."""

    def __init__(self, script: dict, end: int):
        self.config = SimpleNamespace(amplitude_limit=LIMIT)
        self.phase = "idle"
        self.script, self.end, self.shown = script, end, []

    def start(self, b_values=None):
        self.phase = "approaching"
        return [gains(-1.0)]

    def on_sample(self, step, time, y1, y2):
        self.shown.append(step)
        if step >= self.end:
            self.phase = "done"
        return [gains(a) for a in self.script.get(step, ())]


class RecordingLoop:
    """Samples ``w`` from ``displacements`` (0 elsewhere); records when gains switch."""

    def __init__(self, displacements: dict):
        self.step_count, self.time = 0, 0.0
        self.displacements, self.switches = displacements, []

    def read(self):
        return self.displacements.get(self.step_count, 0.0), 0.0

    def set_gains(self, law, *, enabled, kick_force, kick_samples):
        self.switches.append((self.step_count, law.a))

    def advance(self, y1, y2):
        self.step_count += 1
        self.time += 1e-3


@pytest.mark.parametrize("lead", [0, 5])
def test_gains_decided_on_sample_k_answer_from_k_plus_1_plus_lead(lead):
    scheduler = ScriptedScheduler({10: [-2.0], 20: [-3.0, -4.0]}, end=40)
    loop = RecordingLoop({3: 0.5})  # over the limit while the start's gains wait (lead 5)
    run_sweep(scheduler, loop, max_time=1.0, gains_lead=lead)
    # the start is decided on sample 0; two gains of one decision switch together
    assert loop.switches == [(1 + lead, -1.0), (11 + lead, -2.0), (21 + lead, -3.0),
                             (21 + lead, -4.0)]
    # samples answered with the old gains are not shown, unless over the limit
    waiting = {*range(0, 1 + lead), *range(11, 11 + lead), *range(21, 21 + lead)} - {3}
    assert scheduler.shown == [k for k in range(41) if k not in waiting]
