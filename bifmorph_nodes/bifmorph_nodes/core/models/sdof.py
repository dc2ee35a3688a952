"""The single-degree-of-freedom oscillator of Eq. (1) (Section 2.1).

``m x'' + c x' + k x = f`` with outputs ``y1 = x`` and ``y2 = x'``.

Sign mapping to :class:`~.feedback.FeedbackLaw` (``f = a y1 + b y2 + beta y1^3
- gamma y1^5``):

* the paper's supercritical law ``a x - beta_p x^3`` (``beta_p > 0``) is
  ``FeedbackLaw(a=a, beta=-beta_p)`` (:func:`supercritical_law`); the origin
  loses stability at ``a = k`` and the new fixed points are
  ``x = +-sqrt((a - k) / beta_p)``;
* the paper's subcritical law ``a x + beta_p x^3 - gamma_p x^5`` is
  ``FeedbackLaw(a=a, beta=beta_p, gamma=gamma_p)`` (:func:`subcritical_law`);
  at ``a = k`` the state jumps to ``x = +-sqrt(beta_p / gamma_p)``.

:func:`equilibria` solves the general case in the FeedbackLaw's own signs.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..loop.feedback import FeedbackLaw
from ..validation import ParameterError, require_positive, require_real
from .plant import SecondOrderPlant


@dataclass(frozen=True)
class SdofParameters:
    """Mass, damping and stiffness of Eq. (1) (all > 0, as the paper assumes)."""

    m: float = 1.0
    c: float = 1.0
    k: float = 1.0

    def __post_init__(self):
        for name in ("m", "c", "k"):
            object.__setattr__(self, name, require_positive(name, getattr(self, name)))


class SdofModel(SecondOrderPlant):
    """Eq. (1) as a :class:`SecondOrderPlant` with outputs ``(x, x')``.

    ``y2 = x'`` is a velocity, not a function of ``w = x``: :attr:`output_matrix`
    (which maps ``w`` only) has a zero second row, and :meth:`outputs` and
    :meth:`output_matrix_state` (which see the full state ``[x, x']``) are
    overridden to return the velocity. Loops built from
    ``output_matrix_state()`` therefore feed back ``b x'``.
    """

    dof = 1
    output_names = ("x", "x'")

    def __init__(self, params: SdofParameters | None = None):
        self.params = params if params is not None else SdofParameters()
        p = self.params
        self._stiffness = sp.csr_matrix([[-p.k / p.m]])
        self._damping = sp.csr_matrix([[-p.c / p.m]])
        self._input = np.array([1.0 / p.m])
        self._output = np.array([[1.0], [0.0]])  # x; x' is read from the state below

    def output_matrix_state(self) -> np.ndarray:
        return np.eye(2)

    def outputs(self, state: np.ndarray) -> np.ndarray:
        return np.asarray(state, dtype=float)[:2].copy()


def pitchfork_gain(params: SdofParameters) -> float:
    """The linear gain ``a = k`` at which the origin loses stability (Section 2.1)."""
    return params.k


def supercritical_law(a: float, beta: float) -> FeedbackLaw:
    """The paper's ``a x - beta x^3`` (``beta > 0``) as a FeedbackLaw (``beta -> -beta``)."""
    return FeedbackLaw(a=a, beta=-require_positive("beta", beta))


def subcritical_law(a: float, beta: float, gamma: float) -> FeedbackLaw:
    """The paper's ``a x + beta x^3 - gamma x^5`` (both > 0) as a FeedbackLaw (same signs)."""
    return FeedbackLaw(a=a, beta=require_positive("beta", beta),
                       gamma=require_positive("gamma", gamma))


def supercritical_fixed_points(a: float, params: SdofParameters,
                               beta: float) -> tuple[float, float]:
    """``(-x*, x*)`` with ``x* = sqrt((a - k) / beta)`` for the paper's ``a x - beta x^3``.

    Raises
    ------
    ParameterError
        If ``a <= k`` (no bifurcated fixed points yet) or ``beta <= 0``.
    """
    a = require_real("a", a)
    beta = require_positive("beta", beta)
    if a <= params.k:
        raise ParameterError(f"a must exceed k = {params.k:g} for the bifurcated fixed points, "
                             f"got {a:g}")
    x = math.sqrt((a - params.k) / beta)
    return -x, x


def subcritical_jump(beta: float, gamma: float) -> float:
    """Jump ``sqrt(beta / gamma)`` at ``a = k`` for the paper's ``a x + beta x^3 - gamma x^5``."""
    return math.sqrt(require_positive("beta", beta) / require_positive("gamma", gamma))


def equilibria(params: SdofParameters, law: FeedbackLaw) -> np.ndarray:
    """All real equilibria (ascending) of ``k x = a x + beta x^3 - gamma x^5`` (law's signs).

    Equilibria satisfy ``x = 0`` or ``gamma u^2 - beta u - (a - k) = 0`` with
    ``u = x^2 >= 0``. Saturation and ``law.b`` (which multiplies ``x' = 0``)
    play no role. ``law.cubic_output`` must be 0 (the nonlinearity on ``x``).
    """
    if law.cubic_output != 0:
        raise ParameterError(f"law.cubic_output must be 0 for the SDOF (acts on x), "
                             f"got {law.cubic_output}")
    detune = law.a - params.k
    if law.gamma == 0.0:
        squares = [-detune / law.beta] if law.beta != 0.0 else []
    else:
        disc = law.beta ** 2 + 4.0 * law.gamma * detune
        squares = [] if disc < 0 else [(law.beta + s * math.sqrt(disc)) / (2 * law.gamma)
                                       for s in (-1.0, 1.0)]
    roots = {0.0}
    for u in squares:
        if u > 0:
            roots.update((-math.sqrt(u), math.sqrt(u)))
    return np.array(sorted(roots))
