"""Sub- or supercritical pitchfork, and the nonlinear design that interrogates it.

At a pitchfork point the closed loop ``X' = J X + F(X)`` has a simple real
eigenvalue 0 with right/left eigenvectors ``J q = 0``, ``p^T J = 0``,
``p^T q = 1``. Both nonlinearities are odd (the panel's stretching and the
feedback's ``beta y^3 - gamma y^5``), so the centre-manifold reduction on the
amplitude ``xi`` of ``q`` (scaled so that ``y1(q) = 1``: ``xi`` is the
deflection at the station) has no even terms::

    xi' = sigma_a (a - a*) xi + c3 xi^3 + c5 xi^5 + ...,
    c3 = p^T [0; N(q_w)] + beta p^T B (y_c(q))^3,     c5 ~ -gamma p^T B (y_c(q))^5,

as for the SDOF oscillator of Section 2.1 (``m x'' + c x' + (k - a) x = beta x^3``).
``c3 < 0``: supercritical, a stable pair of equilibria ``xi^2 = -sigma_a (a - a*) / c3``
grows past the point; ``c3 > 0``: subcritical, the unstable pair shrinks onto
the point from before it and the state jumps, with ``c5 < 0`` to the outer
equilibria ``xi^2 = -c3 / c5`` at the point (Section 2.1: ``sqrt(beta / gamma)``).
``c5`` keeps only the direct quintic (the cubic terms' own fifth-order
contribution through the manifold is left out): the jump is an estimate, the
simulation measures it (:func:`.criticality.limit_cycle_amplitude`).

Equilibria do not depend on the hold, so the pitchfork, its branch and its
type are the same on the continuous loop and on every sampled loop.

Designs (:func:`recommended_law`):

- supercritical (the default for the sweep): the Hopf design
  :data:`.criticality.DEFAULT_LAW` (``beta = -1e4``, force limit 30) -- at a
  divergence (``a > 0``) its cubic stabilizes, so the branch is a small
  static deflection and the sweep detects the sign change of the real mode's
  growth rate; the controller keeps one law for both kinds;
- subcritical (:func:`subcritical_pitchfork_law`): ``beta`` a multiple of the
  neutral gain and ``gamma`` set for a chosen jump, for a sweep that detects
  the jump.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..loop.feedback import FeedbackLaw
from ..validation import ParameterError, require_positive, require_real
from .boundary import BoundaryPoint
from .criticality import DEFAULT_FORCE_LIMIT, DEFAULT_LAW, POLARIZATION_SCALE
from .stability import CONTINUOUS, eigenvectors, loop_matrices, require_plant

#: Cubic gain of the subcritical design as a multiple of the neutral (c3 = 0) gain: far
#: enough from the degenerate point that c3 is dominated by the feedback.
SUBCRITICAL_BETA_FACTOR = 3.0
#: Default jump of the subcritical design, in ``y1`` (the sweep's ``jump_amplitude`` 0.02 is
#: its detection threshold; 0.03 clears it; the Hopf design's cycle is 0.064).
PITCHFORK_JUMP = 0.03
#: ``|c3|`` below this fraction of its largest part counts as degenerate.
DEGENERATE_FRACTION = 1e-6


@dataclass(frozen=True, eq=False)
class PitchforkCriticality:
    """The cubic normal-form coefficient at a pitchfork point and what it predicts.

    Attributes
    ----------
    point : BoundaryPoint
    law : FeedbackLaw
        The nonlinear gains used (``a``, ``b`` are the point's).
    cubic_coefficient : float
        ``c3`` (``xi`` normalised so that ``y1(q) = 1``).
    kind : {'supercritical', 'subcritical', 'degenerate'}
    structural_part, feedback_part : float
        ``c3 = structural_part + beta * feedback_part``.
    quintic_coefficient : float
        ``c5`` from ``gamma`` alone.
    neutral_beta : float
        The cubic gain at which ``c3 = 0`` (``inf`` if the cubic cannot change it).
    growth_slope : float
        ``d lambda / d a`` of the real mode at the point.
    amplitude_coefficient : float
        Small equilibria have ``|y1| = amplitude_coefficient * sqrt(|a - a*|)``:
        past the point when supercritical (stable), before it when subcritical
        (unstable: the kick a jump needs).
    jump_amplitude : float or None
        Subcritical with ``c5 < 0``: ``|y1|`` of the outer equilibria at the point,
        ``sqrt(-c3 / c5)``; None otherwise.
    mode : ndarray
        ``q`` (first-order state), ``y1(q) = 1``.
    """

    point: BoundaryPoint
    law: FeedbackLaw
    cubic_coefficient: float
    kind: str
    structural_part: float
    feedback_part: float
    quintic_coefficient: float
    neutral_beta: float
    growth_slope: float
    amplitude_coefficient: float
    jump_amplitude: float | None
    mode: np.ndarray

    def predicted_amplitude(self, a: float) -> float | None:
        """``|y1|`` of the small equilibria at ``a`` (None on the side without them)."""
        mu = self.growth_slope * (require_real("a", a) - self.point.a)
        if self.kind == "degenerate" or mu * self.cubic_coefficient > 0:
            return None
        return self.amplitude_coefficient * math.sqrt(abs(a - self.point.a))

    @property
    def fold_a(self) -> float | None:
        """Subcritical with ``c5 < 0``: the fold of the outer branches,
        ``mu_f = c3^2 / (4 c5)`` (before the point); None otherwise."""
        if self.jump_amplitude is None:
            return None
        mu = self.cubic_coefficient ** 2 / (4.0 * self.quintic_coefficient)
        return self.point.a + mu / self.growth_slope

    def outer_amplitude(self, a: float) -> float | None:
        """``|y1|`` of the stable outer equilibria at ``a`` (the state the jump settles on):
        ``xi^2 = (c3 + sqrt(c3^2 - 4 c5 mu)) / (-2 c5)``, ``mu = sigma_a (a - a*)``; None
        when there are none (not subcritical with ``c5 < 0``, or ``a`` short of the fold)."""
        mu = self.growth_slope * (require_real("a", a) - self.point.a)
        if self.jump_amplitude is None:
            return None
        c3, c5 = self.cubic_coefficient, self.quintic_coefficient
        discriminant = c3 ** 2 - 4.0 * c5 * mu
        if discriminant < 0:
            return None
        return math.sqrt((c3 + math.sqrt(discriminant)) / (-2.0 * c5))

    def branch_state(self, amplitude: float) -> np.ndarray:
        """The state ``amplitude * q`` (at rest, ``y1 = amplitude``): a kick along the mode."""
        return require_real("amplitude", amplitude) * self.mode


def classify_pitchfork(plant, point: BoundaryPoint,
                       law: FeedbackLaw | None = None) -> PitchforkCriticality:
    """Cubic (and direct quintic) normal-form coefficients at a pitchfork point.

    Parameters
    ----------
    plant : SecondOrderPlant
        Its ``nonlinear_acceleration`` must be odd (cubic at leading order).
    point : BoundaryPoint
        A pitchfork point (any loop: equilibria do not depend on the hold).
    law : FeedbackLaw, optional
        Supplies ``beta``, ``gamma`` and ``cubic_output`` (default: linear feedback).

    Returns
    -------
    PitchforkCriticality

    Raises
    ------
    ParameterError
        If ``point`` is not a pitchfork, ``law`` not a FeedbackLaw, or the
        critical mode does not move the first output (``y1(q) = 0``).
    """
    require_plant(plant)
    if not isinstance(point, BoundaryPoint) or point.kind != "pitchfork":
        raise ParameterError(f"point must be a pitchfork BoundaryPoint, got {point!r}")
    law = FeedbackLaw() if law is None else law
    if not isinstance(law, FeedbackLaw):
        raise ParameterError(f"law must be a FeedbackLaw, got {law!r}")
    law = law.with_gains(a=point.a, b=point.b)
    mats = loop_matrices(plant, CONTINUOUS)
    q, p = eigenvectors(mats.closed(point.a, point.b), 0.0)  # p^H q = 1
    outputs = plant.output_matrix_state()
    y1 = complex(outputs[0] @ q)
    if abs(y1) <= 1e-12 * np.linalg.norm(q) * np.linalg.norm(outputs[0]):
        raise ParameterError("the critical mode does not move y1: the pitchfork cannot be "
                             "normalised on the station's deflection")
    q, p = (q / y1).real, (p * np.conj(y1)).real  # real mode, y1(q) = 1, p^T q = 1
    n = plant.dof
    scale = POLARIZATION_SCALE / max(float(np.abs(q[:n]).max()), np.finfo(float).tiny)
    cubic_plant = plant.nonlinear_acceleration(scale * q[:n]) / scale ** 3
    structural = float(p[n:] @ cubic_plant)
    feedback_output = float(outputs[law.cubic_output] @ q)
    push = float(p @ mats.input)
    feedback = push * feedback_output ** 3
    c3 = structural + law.beta * feedback
    c5 = -law.gamma * push * feedback_output ** 5
    slope = push * float(outputs[0] @ q)  # d lambda / d a = p^T B C1 q
    size = max(abs(structural), abs(law.beta * feedback))
    if size == 0 or abs(c3) <= DEGENERATE_FRACTION * size:
        kind = "degenerate"
    else:
        kind = "subcritical" if c3 > 0 else "supercritical"
    coefficient = math.sqrt(abs(slope / c3)) if kind != "degenerate" else math.inf
    jump = math.sqrt(-c3 / c5) if kind == "subcritical" and c5 < 0 else None
    neutral = -structural / feedback if feedback != 0 else math.inf
    return PitchforkCriticality(point, law, c3, kind, structural, feedback, c5, neutral,
                                slope, coefficient, jump, q)


def subcritical_pitchfork_law(plant, point: BoundaryPoint, *,
                              jump_amplitude: float = PITCHFORK_JUMP,
                              beta_factor: float = SUBCRITICAL_BETA_FACTOR,
                              force_limit: float = DEFAULT_FORCE_LIMIT) -> FeedbackLaw:
    """``beta y^3 - gamma y^5`` that makes the pitchfork subcritical with a chosen jump.

    ``beta = beta_factor * neutral_beta`` (destabilizing, the sign of ``a``),
    ``gamma`` from ``jump^2 = -c3 / c5`` (Section 2.1's ``sqrt(beta / gamma)``
    for the SDOF); ``a``, ``b`` are the point's.

    Raises
    ------
    ParameterError
        For bad arguments, or when the cubic feedback cannot change the type.
    """
    jump_amplitude = require_positive("jump_amplitude", jump_amplitude)
    beta_factor = require_positive("beta_factor", beta_factor)
    linear = classify_pitchfork(plant, point)
    if not math.isfinite(linear.neutral_beta):
        raise ParameterError("the cubic feedback does not enter this pitchfork's normal form")
    # the neutral gain has the sign of the feedback's part when the plant alone is
    # supercritical; past it (same sign, larger) c3 > 0
    beta = beta_factor * abs(linear.neutral_beta) * math.copysign(1.0, linear.feedback_part)
    c3 = linear.structural_part + beta * linear.feedback_part
    # the cubic acts on y1 and y1(q) = 1: c5 = -gamma p^T B = -gamma * feedback_part
    gamma = c3 / (linear.feedback_part * jump_amplitude ** 2)
    return FeedbackLaw(a=point.a, b=point.b, beta=beta, gamma=gamma, force_limit=force_limit)


def recommended_law(kind: str, plant=None, point: BoundaryPoint | None = None, *,
                    subcritical: bool = False) -> FeedbackLaw:
    """The nonlinear design a sweep of this kind of point uses (set ``a``, ``b`` after).

    ``'hopf'``: :data:`.criticality.DEFAULT_LAW` (subcritical flutter, saturated).
    ``'pitchfork'``: the same law (supercritical there: detect the sign change of the real
    mode's growth rate), or with ``subcritical=True`` :func:`subcritical_pitchfork_law`
    for ``plant`` and ``point``.
    """
    if kind == "hopf" or (kind == "pitchfork" and not subcritical):
        return DEFAULT_LAW
    if kind == "pitchfork":
        if plant is None or point is None:
            raise ParameterError("the subcritical pitchfork design needs the plant and the point")
        return subcritical_pitchfork_law(plant, point)
    raise ParameterError(f"kind must be one of ('hopf', 'pitchfork'), got {kind!r}")
