"""The nonlinear feedback law of Eqs. (1), (5) and (12).

``f = a y1 + b y2 + beta y1^3 - gamma y1^5``, saturated at ``|f| <= force_limit``.

For the panel ``y1 = w(x_s)`` and ``y2 = w'(x_s)`` (Eq. (12)); for the 2-DOF
system ``y1 = x1``, ``y2 = x2`` (Eq. (5), with the cubic acting on ``x2``
through :attr:`FeedbackLaw.cubic_output`). The linear gains ``a``, ``b`` move
the fixed point across the bifurcation boundary (Eq. (4) does not depend on
``beta``, ``gamma``); the nonlinear terms decide whether the Hopf point is
subcritical (a jump) or supercritical (Section 3). With ``beta < 0`` the
cubic term destabilizes (subcritical, measured in NOTES.md) and
``gamma > 0`` bounds the jump, like the ``beta x^3 - gamma x^5`` design of
Section 2.1.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..validation import ParameterError, require_choice, require_real


@dataclass(frozen=True)
class FeedbackLaw:
    """Gains of ``f = a y1 + b y2 + beta y^3 - gamma y^5`` with saturation.

    Parameters
    ----------
    a, b : float
        Linear gains (the controlled parameters of the paper).
    beta, gamma : float
        Cubic and quintic gains on the output named by ``cubic_output``.
    force_limit : float
        Actuator saturation ``|f| <= force_limit`` (> 0; ``inf`` for none).
    cubic_output : {0, 1}
        Which output the nonlinear terms act on: 0 for ``y1`` (the panel's
        ``w``), 1 for ``y2`` (the 2-DOF design ``beta x2^3`` of Section 3).
    """

    a: float = 0.0
    b: float = 0.0
    beta: float = 0.0
    gamma: float = 0.0
    force_limit: float = math.inf
    cubic_output: int = 0

    def __post_init__(self):
        for name in ("a", "b", "beta", "gamma"):
            require_real(name, getattr(self, name))
        limit = require_real("force_limit", self.force_limit, finite=False)
        if not limit > 0:  # also rejects NaN
            raise ParameterError(f"force_limit must be > 0 (inf for no limit), got {limit}")
        require_choice("cubic_output", self.cubic_output, (0, 1))

    @property
    def is_linear(self) -> bool:
        """True when ``beta = gamma = 0``."""
        return self.beta == 0.0 and self.gamma == 0.0

    @property
    def gain_row(self) -> np.ndarray:
        """Linear gains ``[a, b]`` acting on ``(y1, y2)``."""
        return np.array([self.a, self.b])

    def with_gains(self, **gains) -> "FeedbackLaw":
        """A copy with some gains replaced (validated again)."""
        return replace(self, **gains)

    def requested_force(self, y1: float, y2: float) -> float:
        """The unsaturated force for outputs ``(y1, y2)``."""
        z = y1 if self.cubic_output == 0 else y2
        z2 = z * z
        return self.a * y1 + self.b * y2 + z * z2 * (self.beta - self.gamma * z2)

    def force(self, y1: float, y2: float) -> tuple[float, bool]:
        """``(f, saturated)``: the force after saturation and whether it was clipped."""
        f = self.requested_force(y1, y2)
        if abs(f) > self.force_limit:
            return math.copysign(self.force_limit, f), True
        return f, False

    def derivative(self, y1: float, y2: float) -> np.ndarray:
        """``(df/dy1, df/dy2)`` of the unsaturated law (for Newton)."""
        z = y1 if self.cubic_output == 0 else y2
        dz = 3.0 * self.beta * z * z - 5.0 * self.gamma * z ** 4
        grad = self.gain_row.copy()
        grad[self.cubic_output] += dz
        return grad
