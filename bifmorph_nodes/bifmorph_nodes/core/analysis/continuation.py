"""Pseudo-arclength continuation of a bifurcation boundary in the (a, b) plane."""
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
    require_sorted_finite,
)
from .boundary import (
    NEWTON_MAXITER,
    BoundaryPoint,
    hopf_point,
    pitchfork_point,
    point_tolerance,
    static_scale,
)
from .stability import (
    CONTINUOUS,
    CriticalEigenvalue,
    Loop,
    LoopMatrices,
    _critical,
    _tracked,
    loop_matrices,
)

#: Continuation step limits in the scaled arclength (a / a_scale, b / b_span).
CONTINUATION_STEP = 0.03


CONTINUATION_MIN_STEP = 1e-5


CONTINUATION_MAX_STEP = 0.2


#: Corrector iterations before a continuation step is halved.
CORRECTOR_MAXITER = 8


@dataclass
class _State:
    a: float
    b: float
    crit: CriticalEigenvalue


def continue_boundary(plant, loop: Loop = CONTINUOUS, *,
                      b_range: tuple[float, float] | None = None, b_values=None,
                      kind: str = "hopf", direction: int = -1, step: float = CONTINUATION_STEP,
                      max_step: float = CONTINUATION_MAX_STEP, max_points: int = 400,
                      tol: float | None = None) -> tuple[BoundaryPoint, ...]:
    """Follow a Hopf or pitchfork boundary in ``(a, b)`` by pseudo-arclength continuation.

    The curve ``sigma(a, b) = 0`` of one tracked eigenvalue is followed from
    the first such point at the lower end of the ``b`` range, with a tangent
    predictor and a Newton corrector on the arclength condition, in scaled
    coordinates ``(a / a_scale, b / b_span)``; the step adapts to the
    corrector's work, so the curve may turn in ``b``. It stops when the curve
    leaves the ``b`` range (the last point is solved exactly at the end),
    when a Hopf pair becomes real, or after ``max_points``.

    Parameters
    ----------
    plant : SecondOrderPlant
    loop : ContinuousLoop or SampledLoop
    b_range : (float, float), optional
        Return the continuation points themselves over this range.
    b_values : sequence of float, optional
        Return the boundary solved exactly at these ``b`` (located by
        continuation; every crossing of each value, in curve order).
    kind : {'hopf', 'pitchfork'}
    direction : {-1, +1}
        Side of ``a`` where the starting point is searched.
    step, max_step : float
        Initial and largest scaled arclength step (lower ``max_step`` for a
        denser curve; the default gives ~12 points over b in [-20, 10]).
    max_points : int
    tol : float, optional
        Absolute tolerance on ``a``.

    Returns
    -------
    tuple of BoundaryPoint
        Each with its frequency; ``status='preceded'`` where another
        eigenvalue is already unstable (the tracked curve is hidden there).

    Raises
    ------
    ParameterError
        For bad arguments (exactly one of ``b_range`` and ``b_values``).
    ConvergenceError
        If no starting point is found or the corrector fails at the minimum step.
    """
    mats = loop_matrices(plant, loop)
    require_choice("kind", kind, ("hopf", "pitchfork"))
    direction = require_choice("direction", direction, (-1, 1))
    step = require_positive("step", step)
    max_step = require_positive("max_step", max_step)
    max_points = require_int("max_points", max_points, minimum=2)
    if (b_range is None) == (b_values is None):
        raise ParameterError("give exactly one of b_range and b_values")
    if b_range is not None:
        if len(b_range) != 2:
            raise ParameterError(f"b_range must be (b_min, b_max), got {b_range!r}")
        b_lo, b_hi = require_sorted_finite("b_range", b_range)
        targets = None
    else:
        targets = require_sorted_finite("b_values", b_values)
        b_lo, b_hi = targets[0], targets[-1]
    start = (pitchfork_point(plant, b_lo, loop) if kind == "pitchfork"
             else hopf_point(plant, b_lo, loop, direction=direction, tol=tol))
    tol = point_tolerance(tol, abs(start.a))
    if kind == "pitchfork":
        crit0 = _tracked(mats, start.a, b_lo, 1.0 if loop.sampled else 0.0)
    else:
        crit0 = _critical(mats, start.a, b_lo)
    a_scale = max(abs(start.a), static_scale(mats))
    b_span = max(b_hi - b_lo, 1e-12 * max(1.0, abs(b_lo)))
    tracer = _Tracer(mats, kind, tol, a_scale, b_span)
    state = tracer.correct_at_b(_State(start.a, b_lo, crit0), b_lo)
    if targets is not None and b_lo == b_hi:
        return (tracer.point(state),)
    path = tracer.trace(state, b_lo, b_hi, min(step, max_step), max_step, max_points)
    if targets is None:
        return tuple(tracer.point(s) for s in path)
    return tuple(tracer.point(s) for s in tracer.at_targets(path, targets))


class _Tracer:
    """Pseudo-arclength continuation of one eigenvalue's ``sigma = 0`` curve."""

    def __init__(self, mats: LoopMatrices, kind: str, tol: float, a_scale: float,
                 b_span: float):
        self.mats, self.kind, self.tol = mats, kind, tol
        self.scale = np.array([a_scale, b_span])

    def evaluate(self, a: float, b: float, near: complex) -> CriticalEigenvalue:
        crit = _tracked(self.mats, a, b, near)
        if self.kind == "pitchfork" and crit.eigenvalue.imag != 0.0:
            raise ConvergenceError(f"the tracked real eigenvalue became complex at "
                                   f"(a, b) = ({a:.6g}, {b:.6g})")
        return crit

    def correct_at_b(self, state: _State, b: float) -> _State:
        """Newton in ``a`` at fixed ``b`` on the tracked eigenvalue."""
        a, crit = state.a, state.crit
        for _ in range(NEWTON_MAXITER):
            crit = self.evaluate(a, b, crit.eigenvalue)
            da = -crit.growth_rate / crit.gradient[0]
            a += da
            if abs(da) <= self.tol:
                crit = self.evaluate(a, b, crit.eigenvalue)
                return _State(a, b, crit)
        raise ConvergenceError(f"Newton in a did not converge at b = {b:g}")

    def tangent(self, state: _State, previous: np.ndarray | None) -> np.ndarray:
        grad = np.array(state.crit.gradient) * self.scale
        t = np.array([-grad[1], grad[0]])
        t /= np.linalg.norm(t)
        reference = previous if previous is not None else np.array([0.0, 1.0])
        return t if t @ reference >= 0 else -t

    def correct(self, guess: np.ndarray, tangent: np.ndarray, near: complex):
        """Newton on ``[sigma = 0, tangent . (u - guess) = 0]`` in scaled ``u``."""
        u = guess.copy()
        for iteration in range(1, CORRECTOR_MAXITER + 1):
            a, b = u * self.scale
            crit = self.evaluate(a, b, near)
            near = crit.eigenvalue
            jac = np.array([np.array(crit.gradient) * self.scale, tangent])
            rhs = -np.array([crit.growth_rate, tangent @ (u - guess)])
            try:
                du = np.linalg.solve(jac, rhs)
            except np.linalg.LinAlgError:
                return None, iteration
            u = u + du
            if abs(du[0]) * self.scale[0] <= self.tol and abs(du[1]) * self.scale[1] <= self.tol:
                a, b = u * self.scale
                return _State(a, b, self.evaluate(a, b, near)), iteration
        return None, CORRECTOR_MAXITER

    def trace(self, state: _State, b_lo: float, b_hi: float, step: float, max_step: float,
              max_points: int) -> list[_State]:
        path = [state]
        t = self.tangent(state, None)
        ds = step
        while len(path) < max_points:
            u = np.array([state.a, state.b]) / self.scale
            new, iterations = self.correct(u + ds * t, t, state.crit.eigenvalue)
            if new is None or not self._same_branch(state, new):
                ds *= 0.5
                if ds < CONTINUATION_MIN_STEP:
                    raise ConvergenceError(
                        f"continuation failed after (a, b) = ({state.a:.6g}, {state.b:.6g}): "
                        f"the corrector did not converge at the minimum step")
                continue
            if not b_lo <= new.b <= b_hi:
                end = b_hi if new.b > b_hi else b_lo
                frac = (end - state.b) / (new.b - state.b)
                guess = _State(state.a + frac * (new.a - state.a), end, state.crit)
                path.append(self.correct_at_b(guess, end))
                break
            path.append(new)
            if self.kind == "hopf" and new.crit.frequency == 0.0:
                break  # the pair has become real (Bogdanov-Takens-like end)
            t = self.tangent(new, t)
            state = new
            if iterations <= 3:
                ds = min(1.5 * ds, max_step)
            elif iterations >= 6:
                ds = max(0.5 * ds, CONTINUATION_MIN_STEP)
        return path

    def _same_branch(self, old: _State, new: _State) -> bool:
        """Reject a step whose tracked eigenvalue jumped (a mode swap in the predictor)."""
        jump = abs(new.crit.eigenvalue - old.crit.eigenvalue)
        return jump <= 0.25 * max(abs(old.crit.eigenvalue), 1.0)

    def at_targets(self, path: list[_State], targets) -> list[_State]:
        """The curve solved at each target ``b``, in curve order (every crossing)."""
        found = [path[0]] if path[0].b in targets else []
        for prev, cur in zip(path[:-1], path[1:], strict=True):
            inside = [b for b in targets
                      if min(prev.b, cur.b) < b < max(prev.b, cur.b) or b == cur.b]
            inside.sort(reverse=bool(cur.b < prev.b))
            for b in inside:
                if b == cur.b:
                    found.append(cur)
                    continue
                frac = (b - prev.b) / (cur.b - prev.b)
                guess = _State(prev.a + frac * (cur.a - prev.a), b, prev.crit)
                found.append(self.correct_at_b(guess, b))
        return found

    def point(self, state: _State) -> BoundaryPoint:
        """A :class:`BoundaryPoint` for a converged state, with its observability status."""
        crit = state.crit
        ev = np.linalg.eigvals(self.mats.closed(state.a, state.b))
        for tracked in {crit.eigenvalue, crit.eigenvalue.conjugate()}:
            ev = np.delete(ev, np.argmin(np.abs(ev - tracked)))
        rates = self.mats.growth_rates(ev)
        hidden = bool(np.any(rates > self.mats.neutral_scale(ev)))
        outward = math.copysign(1.0, state.a) if state.a != 0 else 1.0
        sign = int(math.copysign(1.0, crit.gradient[0] * outward))
        if self.kind == "hopf":
            kind, frequency, change = "hopf", crit.frequency, 2 * sign
        else:
            kind, frequency, change = "pitchfork", 0.0, sign
        return BoundaryPoint(kind, float(state.a), float(state.b), frequency,
                             (state.a - self.tol, state.a + self.tol), 2 * self.tol,
                             "preceded" if hidden else "converged", self.mats.loop, change)
