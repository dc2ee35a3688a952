"""Which fits and probes a margin sweep may trust (issue 14, item 6).

A sweep must find the *first* crossing from the stable side whatever one
window holds: a noise burst or a spurious mode in one dwell, a flutter-margin
prediction far off, an unstable probe of another mode. The rules, applied by
:class:`.sweep.SweepScheduler`:

- an approach fit is accepted only if its mode pair continues the previous
  accepted pair (:func:`pair_discontinuity`); otherwise the dwell is measured
  again at the same ``a``, and two agreeing measurements outvote one outlier;
- a bisection probe is accepted only if its least-damped mode is a mode of
  the stable side's pair (:func:`mode_mismatch`), so the bracket's ends
  are the same mode;
- the prediction is trusted only within ``trust_region`` of ``|a|`` past the
  last stable probe, and no probe goes further than that past it;
- when a rule fails repeatedly, or the prediction is refuted, the sweep ramps
  from the last stable ``a`` in steps of ``fallback_step`` of ``|a|``
  (:func:`fallback_probe`);
- a closing bracket's next point is the Illinois regula falsi zero
  (:func:`illinois_root`), for the flutter and the divergence sweep alike.

Pure functions of the fitted modes; nothing here knows about the plant.
"""
from __future__ import annotations

from collections.abc import Sequence

from ..analysis.onset import ModeEstimate

#: Relative frequency change allowed between a mode and its match: in the
#: previous approach point's pair, or in the stable side's pair. Along a clean
#: approach (m = 80, h = 0.0005, b in [-4, 4], default 20-unit steps) the pair
#: moves by at most ~1 rad/tau (3 %) per step, and near the onset the pair
#: lies within ~16 % of each other (28.3 and 33.1) while the critical mode is
#: within 6 % of the upper one; the next modes that carry energy after a kick
#: lie 2.5-3x higher (88 and 103 rad/tau, issue 14). 10 % sits between.
MODE_FREQUENCY_TOLERANCE = 0.1
#: Largest change of a pair mode's growth rate (per time unit) between two
#: approach points. On the damping plateau both decay at -0.3 ... -0.5
#: (NOTES.md) and change by < 0.05 per step; across the crossing one default
#: step changes them by up to 0.75 (measured, 20 % at x = 0.45, b = 2: -0.12 to
#: +0.59 and -0.80 to -1.50 from a = -480 to -500). Twice the plateau's decay
#: rate lets a real crossing through and stops a fit of noise with any damping.
MODE_GROWTH_TOLERANCE = 1.0
#: Default trust region: the approach enters bisection within twice the
#: default approach margin (0.03) of the prediction, as before this rule.
DEFAULT_TRUST_REGION_FACTOR = 2.0
#: Default fallback step, a fraction of |a|: the flutter mode's growth rate
#: leaves the damping plateau ~1 % before the onset (NOTES.md), so a probe 1 %
#: past a stable one is at most ~1 % past the onset, where the growth rate is
#: large enough to be sure of (~+0.3 per tau) and far too small to jump within a
#: dwell; a 1 % bracket then closes to 0.1 % in three or four probes.
DEFAULT_FALLBACK_STEP = 0.01
#: Default extra probes of the fallback: 30 steps of 1 % cover a prediction off
#: by 30 % (the issue-14 run was off by 9 %), plus the closing probes.
DEFAULT_FALLBACK_PROBES = 36
#: Default fresh dwells at the same ``a`` after a fit that breaks a rule.
DEFAULT_REMEASUREMENTS = 2


def pair_discontinuity(previous: Sequence[ModeEstimate], current: Sequence[ModeEstimate], *,
                       frequency_tolerance: float = MODE_FREQUENCY_TOLERANCE,
                       growth_tolerance: float = MODE_GROWTH_TOLERANCE) -> str | None:
    """Why ``current`` is not the continuation of the pair ``previous``; None if it is.

    Modes are matched in frequency order. A pair with fewer than two modes
    is never continuous with one that has two.

    Parameters
    ----------
    previous, current : sequence of ModeEstimate
        The pairs fitted at two successive approach points.
    frequency_tolerance : float
        Largest relative frequency change of each mode.
    growth_tolerance : float
        Largest change of each mode's growth rate (per time unit).
    """
    if len(previous) != len(current):
        return f"the fit found {len(current)} modes where the last point had {len(previous)}"
    old = sorted(previous, key=lambda m: m.frequency)
    new = sorted(current, key=lambda m: m.frequency)
    for before, now in zip(old, new, strict=True):
        if abs(now.frequency - before.frequency) > frequency_tolerance * before.frequency:
            return (f"mode {now.frequency:.2f} rad/tau does not continue "
                    f"{before.frequency:.2f} rad/tau (tolerance {frequency_tolerance:.0%})")
        if abs(now.growth_rate - before.growth_rate) > growth_tolerance:
            return (f"the growth rate {now.growth_rate:+.3f} of mode {now.frequency:.2f} does "
                    f"not continue {before.growth_rate:+.3f} (tolerance {growth_tolerance:g})")
    return None


def mode_mismatch(stable_pair: Sequence[ModeEstimate], frequency: float, *,
                  tolerance: float = MODE_FREQUENCY_TOLERANCE) -> str | None:
    """Why a probe's critical mode at ``frequency`` is not one of ``stable_pair``; None if it is.

    Parameters
    ----------
    stable_pair : sequence of ModeEstimate
        The pair of the last stable probe (the side the sweep comes from).
    frequency : float
        Frequency of the probe's least-damped mode (rad per time unit).
    tolerance : float
        Largest relative frequency difference of the same mode.
    """
    if not stable_pair:
        return None  # nothing to compare with: the first probe of a b
    nearest = min(stable_pair, key=lambda m: abs(m.frequency - frequency))
    if abs(frequency - nearest.frequency) <= tolerance * nearest.frequency:
        return None
    return (f"mode {frequency:.2f} rad/tau is not one of the stable side's pair ("
            + ", ".join(f"{m.frequency:.2f}" for m in stable_pair)
            + f"; tolerance {tolerance:.0%})")


def fallback_probe(last_stable: float, step: float, direction: float) -> float:
    """The next probe of the fallback ramp: ``step`` of ``|last_stable|`` past it."""
    return last_stable + direction * step * abs(last_stable)


def illinois_root(lower_a: float, lower_rate: float, upper_a: float, upper_rate: float,
                  kept_side: int) -> float:
    """The regula falsi zero between a stable and an unstable end, Illinois-safeguarded.

    ``kept_side`` is +n when the stable end was replaced n times in a row (the
    unstable end kept), -n for the other way round. An end kept twice or more
    counts at half its growth rate, halved again each further time, so the
    secant of a curved growth rate does not creep from one side.
    """
    if kept_side >= 2:
        upper_rate /= 2 ** (kept_side - 1)
    elif kept_side <= -2:
        lower_rate /= 2 ** (-kept_side - 1)
    return lower_a - lower_rate * (upper_a - lower_a) / (upper_rate - lower_rate)
