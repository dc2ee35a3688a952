"""Interrogation: the sweep that locates the bifurcation boundary, one ``b`` at a time.

:class:`SweepScheduler` (:mod:`.scheduler`) is a ROS-free state machine fed one
sensor sample at a time; each phase lives in its own module: the probes every
phase uses (:mod:`.probing`), the approach and its fallback ramp
(:mod:`.approach`), the bisection (:mod:`.bisection`), the confirmation
(:mod:`.confirmation`) and the recovery to rest (:mod:`.recovery`), with the
rules that keep a sweep on one mode in :mod:`.safeguards`. :mod:`.config`
holds its settings, :mod:`.events` what it answers with, and :func:`run_sweep`
(:mod:`.run`) drives it against a simulated loop.
"""
from .config import DEFAULT_KICK_DURATION, PHASES, SweepConfig, sampled_sweep_config
from .events import (
    BoundaryFound,
    Event,
    GainsCommand,
    MeasuredBoundaryPoint,
    PhaseChange,
    Progress,
    SweepStatus,
)
from .run import run_sweep
from .scheduler import SweepScheduler

__all__ = ["DEFAULT_KICK_DURATION", "PHASES", "BoundaryFound", "Event", "GainsCommand",
           "MeasuredBoundaryPoint", "PhaseChange", "Progress", "SweepConfig", "SweepScheduler",
           "SweepStatus", "run_sweep", "sampled_sweep_config"]
