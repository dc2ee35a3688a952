"""Hopf points of the model on the sampled loop (Newton, bracketed fallback) and their gradients."""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy import optimize

from ..analysis.stability import (
    CriticalEigenvalue,
    critical_eigenvalue,
    stiffness_row_sensitivities,
    tracked_eigenvalue,
)
from ..models.panel import PanelModel, section_damage
from ..validation import BifmorphError, ConvergenceError, require_range, require_real
from .results import LEVEL_MAX

#: Newton iterations (and relative tolerance on a) of the model Hopf solve; 1e-8
#: is far below the measurement sigma (~5e-4 relative) and above eigenvalue noise.
TRACK_MAXITER = 12


TRACK_TOLERANCE = 1e-8


#: Doublings of the outward push (and of a bracket's half width): 0.01 * 2^12 = 41 |a|.
PUSH_DOUBLINGS = 12


#: A Newton step longer than this fraction of |a| is divergence, not convergence (from
#: the linear predictor the first step is < 2 % for levels up to 0.5 at x = 1/2); the
#: bracketed solve takes over.
NEWTON_MAX_STEP = 0.25


#: Brent iterations of the bracketed Hopf solve (superlinear: ~10-15 reach 1e-8).
BRACKET_MAXITER = 100


#: The model Hopf solve starts this fraction of |a| beyond its guess (the linear
#: prediction is within 0.01 % for 10 % mid damage; the push doubles until unstable).
OUTWARD_PUSH = 0.01


#: The final spectrum check accepts a growth rate worth this fraction of |a|.
HOPF_CHECK = 1e-6


#: Largest control period (per hold) at which the healthy m = 80 panel's sampled loop
#: (no latency) still goes unstable through flutter (omega ~ 30) first at every b in
#: [-4, 4]; measured by Hopf solves and the critical frequency. Mode 3 (omega ~ 89)
#: goes first at b = 4 from h = 0.00175 (integrator; 0.0018 both holds), at b = 0 from
#: h = 0.002 (zoh) / 0.0021 (integrator); b = -4 keeps flutter first to h = 0.002.
FLUTTER_FIRST_MAX_PERIOD = {"zoh": 0.0017, "integrator": 0.0017}


class UnsupportedLoopError(BifmorphError):
    """The loop's first instability is not the flutter mode the identifier models."""


@dataclass(frozen=True)
class HealthyPoint:
    a: float
    slope: float                 # da/db along the healthy boundary
    eigenvalue: complex          # the critical (flutter) eigenvalue there
    sensitivity: np.ndarray      # da/dlevel at every candidate, on the identifier's loop


class ModelHopfMixin:
    """Hopf points of the (damaged) model and the healthy one's sensitivities."""

    def healthy_point(self, b: float) -> HealthyPoint:
        """Healthy Hopf point, boundary slope and sensitivities at ``b`` (cached)."""
        b = require_real("b", b)
        if b in self._healthy:
            return self._healthy[b]
        if self._healthy:  # Newton from the nearest known b, first-order predictor
            near_b = min(self._healthy, key=lambda v: abs(v - b))
            near = self._healthy[near_b]
            a, crit = self._hopf_solve(self.model, b, near.a + near.slope * (b - near_b))
        else:
            point = self._boundary(self.model, b, self.loop)
            a = float(getattr(point, "a", point))
            crit = critical_eigenvalue(self.model, a, b, self.loop)
        self._require_flutter(a, b, crit)
        entry = HealthyPoint(a=a, slope=-crit.gradient[1] / crit.gradient[0],
                              eigenvalue=crit.eigenvalue,
                              sensitivity=self._sensitivity(a, b, crit))
        self._healthy[b] = entry
        return entry

    def _require_flutter(self, a: float, b: float, crit: CriticalEigenvalue) -> None:
        """Refuse a loop whose first instability at ``b`` is not the flutter mode."""
        if crit.frequency < self._flutter_frequency_limit:
            return
        raise UnsupportedLoopError(
            f"loop {self.loop.describe()}: its first instability at b = {b:g} (a = {a:.4g}) is "
            f"a mode at omega = {crit.frequency:.4g} rad/tau, not the panel's flutter mode "
            f"(omega below {self._flutter_frequency_limit:.4g}); the identifier needs a loop "
            f"that goes unstable through flutter first: a shorter control period or less "
            f"latency (measured on the healthy m = 80 panel without latency, b in [-4, 4]: "
            f"h <= {FLUTTER_FIRST_MAX_PERIOD['zoh']:g} with hold 'zoh', "
            f"h <= {FLUTTER_FIRST_MAX_PERIOD['integrator']:g} with hold 'integrator')")

    def _sensitivity(self, a: float, b: float, crit: CriticalEigenvalue) -> np.ndarray:
        """``da/dlevel`` at every candidate, on the identifier's own loop."""
        dsigma_dratio = stiffness_row_sensitivities(self.model, a, b, crit.eigenvalue,
                                                    self._stiffness_by_ratio, self.loop)
        # level = 1 - S_r / S_r0 on top of the baseline ratio: dS_r = -S_r0 dlevel
        da_dlevel = self.model.stiffness_ratio * dsigma_dratio / crit.gradient[0]
        return da_dlevel[self._nodes]

    def _hopf_solve(self, plant: PanelModel, b: float, a: float, near: complex | None = None):
        """Hopf point ``(a, critical eigenvalue)`` of ``plant`` at ``b`` from a guess ``a``.

        Newton on the critical eigenvalue (:meth:`_hopf_newton`); if it fails,
        a bracketed solve (:meth:`_hopf_bracketed`). Either answer passes the
        same spectrum check: no mode grows faster than :data:`HOPF_CHECK` of
        ``|a|`` allows.

        Raises
        ------
        ConvergenceError
            When neither solve finds the point (the message gives both reasons).
        """
        try:
            return self._hopf_newton(plant, b, a, near)
        except ConvergenceError as newton_error:
            try:
                return self._hopf_bracketed(plant, b, a)
            except ConvergenceError as bracket_error:
                raise ConvergenceError(f"{bracket_error} (Newton: {newton_error})") from None

    def _hopf_newton(self, plant: PanelModel, b: float, a: float, near: complex | None = None):
        """Newton from a close guess ``a``; raises ConvergenceError rather than wander.

        With ``near`` (the healthy panel's critical eigenvalue at ``b``, which
        a damaged panel's flutter eigenvalue at the predicted ``a`` is close
        to) Newton tracks the eigenvalue nearest it from ``a``. Without, the
        critical mode is identified on the unstable side (the guess pushed
        away from 0 by :data:`OUTWARD_PUSH` until the spectrum has a growing mode):
        on the stable side the spectral abscissa is a plateau (-0.5, modes the
        gains hardly move) with a second mode close to the critical one, where
        nearest-eigenvalue tracking could jump. Newton then follows that mode
        by Rayleigh-quotient tracking; a step longer than :data:`NEWTON_MAX_STEP`
        of ``|a|`` (or away from the guess' sign) ends it, and the whole spectrum
        is checked at the end.
        """
        start, lam = a, near
        if near is None:
            push = math.copysign(OUTWARD_PUSH * max(1.0, abs(a)), a)  # away from a = 0
            for _ in range(PUSH_DOUBLINGS):
                crit = critical_eigenvalue(plant, a + push, b, self.loop)
                if crit.growth_rate > 0:
                    break
                push *= 2.0
            else:
                raise ConvergenceError(f"no instability found beyond a = {a:.9g} at b = {b:g}")
            a, lam = a + push, crit.eigenvalue
        for _ in range(TRACK_MAXITER):
            crit = tracked_eigenvalue(plant, a, b, lam, self.loop)
            step = -crit.growth_rate / crit.gradient[0]
            if not abs(step) <= NEWTON_MAX_STEP * max(1.0, abs(a)):
                raise ConvergenceError(
                    f"Hopf Newton solve at b = {b:g} left the neighbourhood of its guess "
                    f"a = {start:.9g} (step {step:.3g} from a = {a:.9g})")
            a, lam = a + step, crit.eigenvalue
            if abs(step) <= TRACK_TOLERANCE * max(1.0, abs(a)):
                break
        else:
            raise ConvergenceError(
                f"Hopf Newton solve at b = {b:g} did not converge in {TRACK_MAXITER} "
                f"iterations (last a = {a:.9g})")
        return a, self._checked(plant, a, b)

    def _hopf_bracketed(self, plant: PanelModel, b: float, a: float):
        """Brent's method on the spectral abscissa between a stable and an unstable ``a``.

        The bracket grows from the guess: the unstable end outward (away from
        0) and the stable end inward, each by doubling steps of
        :data:`OUTWARD_PUSH` of ``|a|`` (the inward end stops at ``a = 0``,
        where the healthy open loop is stable).
        """
        def rate(value):
            return critical_eigenvalue(plant, value, b, self.loop).growth_rate

        direction = math.copysign(1.0, a) if a != 0 else -1.0
        width = OUTWARD_PUSH * max(1.0, abs(a))
        outer = inner = None
        for _ in range(PUSH_DOUBLINGS):
            if outer is None and rate(a + direction * width) > 0:
                outer = a + direction * width
            if inner is None:
                candidate = a - direction * min(width, abs(a))
                if rate(candidate) <= 0:
                    inner = candidate
            if outer is not None and inner is not None:
                break
            width *= 2.0
        else:
            raise ConvergenceError(
                f"no bracket of a stable and an unstable a found around a = {a:.9g} at "
                f"b = {b:g} (searched {width:.3g} each way)")
        try:
            root = optimize.brentq(rate, inner, outer, xtol=TRACK_TOLERANCE * max(1.0, abs(a)),
                                   rtol=4 * np.finfo(float).eps, maxiter=BRACKET_MAXITER)
        except RuntimeError as error:  # brentq's "failed to converge"
            raise ConvergenceError(f"bracketed Hopf solve at b = {b:g}: {error}") from None
        return root, self._checked(plant, root, b)

    def _checked(self, plant: PanelModel, a: float, b: float) -> CriticalEigenvalue:
        """The critical eigenvalue at ``a``, which must be neutral (a Hopf point)."""
        check = critical_eigenvalue(plant, a, b, self.loop)
        if abs(check.growth_rate) > abs(check.gradient[0]) * HOPF_CHECK * max(1.0, abs(a)):
            raise ConvergenceError(
                f"Hopf solve at b = {b:g} ended at a = {a:.9g} where another mode is critical "
                f"(growth rate {check.growth_rate:.3g})")
        return check

    def model_boundary(self, location: float, level: float, b_values: Sequence[float]
                       ) -> np.ndarray:
        """``a`` of the Hopf point with one-section damage ``level`` at ``location``.

        Newton from the linear predictor at each ``b``, tracking the healthy critical
        eigenvalue (a bracketed solve if Newton fails; see :meth:`_hopf_solve`).
        """
        j = self.locations.index(location)
        region = section_damage(location, require_range("level", level, 0.0, LEVEL_MAX),
                                self.model.sections)
        plant = PanelModel(self.params.with_damage(*self.params.damage, region))
        out = []
        for b in b_values:
            healthy = self.healthy_point(b)
            a_guess = healthy.a + healthy.sensitivity[j] * level
            out.append(self._hopf_solve(plant, b, a_guess, healthy.eigenvalue)[0])
            self.model_solves += 1
        return np.array(out)
