"""Bifurcation points of the origin in the gain plane ``(a, b)``.

Special points in BifurcationKit's vocabulary (:class:`BoundaryPoint`): a
``kind`` (``'hopf'``: a complex pair crosses; ``'pitchfork'``: a real
eigenvalue through 0, or ``z`` through +1; ``'flip'``: a sampled loop's ``z``
through -1; ``'fold'``: the fold of a limit-cycle branch, from
:mod:`.criticality`), the parameter ``a`` at fixed ``b``, the bracketing
``interval`` of ``a``, its width as ``precision``, a ``status`` and the change
in the number of unstable eigenvalues.

- :func:`first_instability` / :func:`hopf_point` move ``a`` away from 0 at
  fixed ``b`` (as the scheduler does) and locate the first crossing of the
  *true* spectral abscissa (sampled: spectral radius) by bracketing and a
  safeguarded Newton iteration on the critical growth rate.
- :func:`pitchfork_point` is exact: with a rank-1 feedback the characteristic
  polynomial at ``lambda = 0`` (``z = 1``) is linear in ``(a, b)``.
- :func:`.continuation.continue_boundary` follows ``sigma(a, b) = 0`` of one tracked
  eigenvalue by pseudo-arclength continuation, so the curve may turn.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..validation import (
    ConvergenceError,
    ParameterError,
    require_choice,
    require_int,
    require_positive,
    require_range,
    require_real,
)
from .stability import (
    CONTINUOUS,
    CriticalEigenvalue,
    Loop,
    LoopMatrices,
    _critical,
    loop_matrices,
    require_loop,
)

#: Kinds of special points.
POINT_KINDS = ("hopf", "pitchfork", "flip", "fold")
#: ``'converged'``: the first instability met from the origin, solved to tolerance;
#: ``'preceded'``: solved, but other eigenvalues are already unstable there (the
#: ROS loop cannot observe it); ``'guess'``: not solved to tolerance.
POINT_STATUSES = ("converged", "preceded", "guess")
#: Default tolerance on ``a``, relative to ``max(1, |a|)``.
HOPF_TOLERANCE = 1e-7
#: Newton iterations allowed per point.
NEWTON_MAXITER = 40
#: Iterations after which a bracket that has not halved is bisected (safeguarded
#: Newton/secant then costs at most twice bisection; measured: 10 % loss at x = 0.3,
#: b = -3, h = 0.0005 left an 8-unit bracket after 40 secant steps without it).
BISECT_AFTER = 2
#: Growth factor of the outward scan in ``a`` (a window of instability narrower
#: than this ratio between two scan points could be stepped over).
SCAN_GROWTH = 1.2
#: First scan step, as a fraction of the plant's static gain scale ``1 / |C A^-1 B|``.
SCAN_FIRST_STEP = 0.05


@dataclass(frozen=True)
class BoundaryPoint:
    """A special point on a bifurcation boundary at fixed ``b``.

    Attributes
    ----------
    kind : {'hopf', 'pitchfork', 'flip', 'fold'}
    a, b : float
        The gains at the point (``a`` is the continuation parameter).
    frequency : float
        Frequency of the critical eigenvalue (0 for a pitchfork), or of the
        limit cycle at a fold, in rad per time unit.
    interval : (float, float)
        ``(a_lower, a_upper)`` bracketing the point.
    precision : float
        ``a_upper - a_lower``.
    status : {'converged', 'preceded', 'guess'}
    loop : ContinuousLoop or SampledLoop
    unstable_change : int
        Change in the number of unstable eigenvalues when ``a`` crosses the
        point moving away from 0 (+2 for a Hopf point met from a stable origin).
    amplitude : float or None
        Limit-cycle amplitude of ``y1`` at the point, when known.
    station : float or None
        Position of the collocated sensor/actuator the point was found with
        (:mod:`.stations`); None for a plant without one (2-DOF, SDOF).
    """

    kind: str
    a: float
    b: float
    frequency: float
    interval: tuple[float, float]
    precision: float
    status: str
    loop: Loop
    unstable_change: int
    amplitude: float | None = None
    station: float | None = None

    def __post_init__(self):
        require_choice("kind", self.kind, POINT_KINDS)
        require_real("a", self.a)
        require_real("b", self.b)
        require_positive("frequency", self.frequency, allow_zero=True)
        lo, hi = (require_real("interval[0]", self.interval[0]),
                  require_real("interval[1]", self.interval[1]))
        if not lo <= hi:
            raise ParameterError(f"interval must satisfy a_lower <= a_upper, got {self.interval}")
        object.__setattr__(self, "interval", (lo, hi))
        require_positive("precision", self.precision, allow_zero=True)
        require_choice("status", self.status, POINT_STATUSES)
        require_loop(self.loop)
        object.__setattr__(self, "unstable_change",
                           require_int("unstable_change", self.unstable_change))
        if self.amplitude is not None:
            require_positive("amplitude", self.amplitude, allow_zero=True)
        if self.station is not None:
            require_range("station", self.station, 0.0, 1.0, low_open=True, high_open=True)


def _kind_of(mats: LoopMatrices, crit: CriticalEigenvalue) -> str:
    lam = crit.eigenvalue
    if lam.imag != 0.0:
        return "hopf"
    if mats.loop.sampled and lam.real < 0:
        return "flip"
    return "pitchfork"


def static_scale(mats: LoopMatrices) -> float:
    """``1 / max |G_i|`` with ``G`` the loop's static gain: the scale of ``a``."""
    n = mats.base.shape[0]
    shifted = mats.base - np.eye(n) if mats.loop.sampled else mats.base
    try:
        gain = mats.output @ np.linalg.solve(shifted, mats.input)
    except np.linalg.LinAlgError:
        return 1.0
    top = float(np.abs(gain).max())
    return 1.0 / top if top > 0 and math.isfinite(top) else 1.0


def point_tolerance(tol, a_scale: float) -> float:
    if tol is None:
        return HOPF_TOLERANCE * max(1.0, a_scale)
    return require_positive("tol", tol)


def first_instability(plant, b: float, loop: Loop = CONTINUOUS, *,
                      direction: int = -1, a_start: float = 0.0,
                      a_bracket: tuple[float, float] | None = None,
                      a_limit: float | None = None, tol: float | None = None) -> BoundaryPoint:
    """The first crossing of the stability boundary met when ``|a|`` grows from 0.

    Parameters
    ----------
    plant : SecondOrderPlant
    b : float
        Fixed second gain.
    loop : ContinuousLoop or SampledLoop
    direction : {-1, +1}
        Sign of ``a`` along the scan (the panel and 2-DOF Hopf points lie at
        ``a < 0``).
    a_start : float
        Where the scan starts (must be stable there): 0, the open loop, by
        default; e.g. -2 for the 2-DOF at b = 1, whose stable interval is (-3, -1).
    a_bracket : (float, float), optional
        Search only here instead: the end nearer to ``a_start`` must be
        stable, the other not.
    a_limit : float, optional
        Largest ``|a - a_start|`` scanned (default ``1e4`` static gain scales).
    tol : float, optional
        Absolute tolerance on ``a`` (default ``HOPF_TOLERANCE * max(1, |a|)``).

    Returns
    -------
    BoundaryPoint
        Of whatever kind the critical eigenvalue crosses with.

    Raises
    ------
    ParameterError
        For bad arguments.
    ConvergenceError
        If the origin is unstable at the start, or no crossing is found
        within ``a_limit``.
    """
    mats = loop_matrices(plant, loop)
    b = require_real("b", b)
    direction = require_choice("direction", direction, (-1, 1))
    a_start = require_real("a_start", a_start)
    scale = static_scale(mats)
    if a_bracket is not None:
        near, far = _check_bracket(mats, b, a_bracket, a_start)
        start = _critical(mats, near, b)
        end = _critical(mats, far, b)
    else:
        limit = 1e4 * scale if a_limit is None else require_positive("a_limit", a_limit)
        near, far, start, end = _scan(mats, b, a_start, direction, scale, limit)
    return _solve_crossing(mats, b, near, far, start, end, tol)


def hopf_point(plant, b: float, loop: Loop = CONTINUOUS, *, direction: int = -1,
               a_start: float = 0.0, a_bracket: tuple[float, float] | None = None,
               a_limit: float | None = None, tol: float | None = None) -> BoundaryPoint:
    """The first Hopf point met when ``|a|`` grows from 0 at fixed ``b``.

    Same arguments as :func:`first_instability`.

    Raises
    ------
    ConvergenceError
        Also when the first instability is not a Hopf point (a pitchfork or flip).
    """
    point = first_instability(plant, b, loop, direction=direction, a_start=a_start,
                              a_bracket=a_bracket, a_limit=a_limit, tol=tol)
    if point.kind != "hopf":
        raise ConvergenceError(
            f"the first instability at b = {b:g} ({loop.describe()}) is a {point.kind} at "
            f"a = {point.a:.6g}, not a Hopf point")
    return point


def pitchfork_point(plant, b: float, loop: Loop = CONTINUOUS) -> BoundaryPoint:
    """The pitchfork point at fixed ``b``: a real eigenvalue through 0 (``z`` through +1).

    Exact: ``det(A + B K C) = det(A) (1 + K C A^-1 B)`` is linear in ``K = [a, b]``
    (sampled: ``A`` -> ``Phi - I``; the zero-order hold and the latency queue
    keep the static gain, so the sampled pitchfork equals the continuous one).

    Returns
    -------
    BoundaryPoint
        ``status`` is ``'preceded'`` when other eigenvalues are already
        unstable on the origin's side of the point.

    Raises
    ------
    ConvergenceError
        If the pitchfork line is parallel to the ``a`` axis (no pitchfork at this ``b``).
    """
    mats = loop_matrices(plant, loop)
    b = require_real("b", b)
    n = mats.base.shape[0]
    shifted = mats.base - np.eye(n) if loop.sampled else mats.base
    gain = mats.output @ np.linalg.solve(shifted, mats.input)
    if abs(gain[0]) < 1e-14 * max(1.0, abs(gain[1])):
        raise ConvergenceError(f"no pitchfork at b = {b:g}: the static gain to y1 vanishes")
    a = float(-(1.0 + b * gain[1]) / gain[0])
    target = 1.0 if loop.sampled else 0.0
    ev = np.linalg.eigvals(mats.closed(a, b))
    residual = float(np.min(np.abs(ev - target)))
    delta = max(1e-7 * max(1.0, abs(a)), 10 * residual)
    inward = -math.copysign(1.0, a) if a != 0 else -1.0
    before = _critical(mats, a + inward * delta, b).unstable_count
    after = _critical(mats, a - inward * delta, b).unstable_count
    status = "converged" if before == 0 else "preceded"
    return BoundaryPoint("pitchfork", a, b, 0.0, (a - delta, a + delta), 2 * delta, status,
                         loop, after - before)


def _check_bracket(mats, b, a_bracket, a_start):
    if len(a_bracket) != 2:
        raise ParameterError(f"a_bracket must be (a_lower, a_upper), got {a_bracket!r}")
    lo, hi = sorted(require_real(f"a_bracket[{i}]", v) for i, v in enumerate(a_bracket))
    near, far = (lo, hi) if abs(lo - a_start) <= abs(hi - a_start) else (hi, lo)
    if _critical(mats, near, b).unstable_count or \
            not _critical(mats, far, b).unstable_count:
        raise ParameterError(
            f"a_bracket {a_bracket!r} must have a stable end nearer to a_start = {a_start:g} "
            f"and an unstable far end at b = {b:g}")
    return near, far


def _scan(mats, b, a_start, direction, scale, limit):
    """Step ``a`` away from ``a_start`` until the origin is unstable; return the bracket."""
    a = a_start
    crit = _critical(mats, a, b)
    if crit.unstable_count:
        raise ConvergenceError(
            f"the origin is already unstable at a = {a_start:g}, b = {b:g} "
            f"({mats.loop.describe()}): growth rate {crit.growth_rate:.4g}")
    first = SCAN_FIRST_STEP * scale
    while abs(a - a_start) < limit:
        # geometric growth in |a|, but never far past the Newton estimate of the crossing
        step = max(first, (SCAN_GROWTH - 1.0) * abs(a))
        slope = direction * crit.gradient[0]
        if slope > 0:
            step = min(step, max(first, 2.0 * -crit.growth_rate / slope))
        a_next = a + direction * min(step, limit - abs(a - a_start) + first)
        nxt = _critical(mats, a_next, b)
        if nxt.unstable_count:
            return a, a_next, crit, nxt
        a, crit = a_next, nxt
    raise ConvergenceError(
        f"no instability for |a - {a_start:g}| <= {limit:g} at b = {b:g} "
        f"({mats.loop.describe()})")


def _solve_crossing(mats, b, near, far, start, end, tol) -> BoundaryPoint:
    """Safeguarded Newton on the critical growth rate inside a stable/unstable bracket."""
    tol = point_tolerance(tol, abs(far))
    stable_a, unstable_a = near, far
    stable, unstable = start, end
    a = _secant(stable_a, stable.growth_rate, unstable_a, unstable.growth_rate)
    widths = [abs(unstable_a - stable_a)]
    for _ in range(NEWTON_MAXITER):
        crit = _critical(mats, a, b)
        if crit.unstable_count:
            unstable_a, unstable = a, crit
        else:
            stable_a, stable = a, crit
        widths.append(abs(unstable_a - stable_a))
        if widths[-1] <= tol:
            break
        slope = crit.gradient[0]
        step = -crit.growth_rate / slope if slope != 0 else math.inf
        a_new = a + step
        lo, hi = sorted((stable_a, unstable_a))
        if len(widths) > BISECT_AFTER and widths[-1] > 0.5 * widths[-1 - BISECT_AFTER]:
            # the ends' critical modes differ (a weakly damped mode that the gains hardly
            # move is critical on the stable side): Newton and the secant on the spectral
            # abscissa stall there, bisection on its sign does not
            a_new = 0.5 * (lo + hi)
        elif not lo < a_new < hi:
            a_new = _secant(stable_a, stable.growth_rate, unstable_a, unstable.growth_rate)
        elif abs(step) < 0.5 * tol:
            # converged from one side: step across to close the bracket
            a_new = a + math.copysign(0.5 * tol, unstable_a - stable_a) * (
                1.0 if crit.unstable_count == 0 else -1.0)
            a_new = min(max(a_new, lo), hi)
        a = a_new
    width = abs(unstable_a - stable_a)
    root = unstable_a if abs(unstable.growth_rate) <= abs(stable.growth_rate) else stable_a
    crit = unstable if root == unstable_a else stable
    interval = tuple(sorted((stable_a, unstable_a)))
    status = "converged" if width <= tol else "guess"  # the stable end is stable: first crossing
    return BoundaryPoint(_kind_of(mats, crit), float(root), b, crit.frequency, interval,
                         width, status, mats.loop,
                         unstable.unstable_count - stable.unstable_count)


def _secant(a0, s0, a1, s1):
    if s1 == s0:
        return 0.5 * (a0 + a1)
    a = a0 - s0 * (a1 - a0) / (s1 - s0)
    lo, hi = sorted((a0, a1))
    margin = 0.05 * (hi - lo)  # keep away from the ends so the bracket shrinks
    return min(max(a, lo + margin), hi - margin)
