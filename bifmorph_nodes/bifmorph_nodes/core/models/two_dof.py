"""The two-degree-of-freedom spring-mass-damper system of Section 2.2.

``M x'' + C x' + K x = [0, f]`` with the force on mass 2 only (Eq. (5)),
outputs ``y = (x1, x2)``. With ``FeedbackLaw(a, b, beta, cubic_output=1)``
the force is ``f = a x1 + b x2 + beta x2^3``, the design of Section 3.

Closed forms (derived from the quartic ``det(M s^2 + C s + K - e2 [a, b]) = 0``
with coefficients ``p4 .. p0``)::

    p4 = m1 m2
    p3 = m1 c2 + m2 (c1 + c2)
    p2 = m2 k1 + (m1 + m2) k2 - m1 b + c1 c2
    p1 = c1 k2 + c2 k1 - (c1 + c2) b - c2 a
    p0 = k1 k2 - (k1 + k2) b - k2 a

* pitchfork (``s = 0``, Eq. (6)): ``p0 = 0``, i.e. ``a = k1 - (k1 + k2) b / k2``;
* Hopf (``s = i omega``, Eq. (7)): ``omega^2 = p1 / p3`` and
  ``p4 omega^4 - p2 omega^2 + p0 = 0``. The paper's ``phi`` is ``-omega^2 = -p1/p3``,
  linear in ``a``: ``phi = alpha a + delta`` with ``alpha = c2/p3``. Eliminating ``a``
  turns Eq. (7) into a quadratic in ``phi``::

      m1 m2 phi^2 + (p2 - k2/alpha) phi + (k1 k2 - (k1 + k2) b + k2 delta/alpha) = 0

  whose negative roots (real ``omega``) are the Hopf points. The smaller root
  ``phi_-`` is the *primary* branch: for the paper's parameters (``c1 = c2``)
  the constant term is ``-k2^2 < 0``, so ``phi_-`` is the only negative root for
  every ``b``. Sensitivities ``dg/dk`` (Eq. (8), Figs. 6-7) follow by implicit
  differentiation of ``F(a, k) = m1 m2 phi^2 + p2 phi + p0 = 0``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..validation import ParameterError, require_positive, require_real
from .plant import SecondOrderPlant

#: Paper's healthy 2-DOF system: m1 = m2 = k1 = k2 = c1 = c2 = 1 (Section 2.2).
PAPER_HEALTHY_VALUE = 1.0
#: A Hopf point bounds the stable region when the two other eigenvalues have real
#: parts below ``-STABLE_MARGIN`` times the spectrum scale (rounding allowance).
STABLE_MARGIN = 1e-9


@dataclass(frozen=True)
class TwoDofParameters:
    """Masses, stiffnesses and dampers of Fig. 2 (all > 0).

    Parameters
    ----------
    m1, m2 : float
        Masses.
    k1, k2 : float
        Spring stiffnesses (ground-mass 1 and mass 1-mass 2); damage lowers them.
    c1, c2 : float
        Damper coefficients in the same arrangement.
    """

    m1: float = PAPER_HEALTHY_VALUE
    m2: float = PAPER_HEALTHY_VALUE
    k1: float = PAPER_HEALTHY_VALUE
    k2: float = PAPER_HEALTHY_VALUE
    c1: float = PAPER_HEALTHY_VALUE
    c2: float = PAPER_HEALTHY_VALUE

    def __post_init__(self):
        for name in ("m1", "m2", "k1", "k2", "c1", "c2"):
            object.__setattr__(self, name, require_positive(name, getattr(self, name)))

    @property
    def mass_matrix(self) -> np.ndarray:
        return np.diag([self.m1, self.m2])

    @property
    def damping_matrix(self) -> np.ndarray:
        return np.array([[self.c1 + self.c2, -self.c2], [-self.c2, self.c2]])

    @property
    def stiffness_matrix(self) -> np.ndarray:
        return np.array([[self.k1 + self.k2, -self.k2], [-self.k2, self.k2]])


class TwoDofModel(SecondOrderPlant):
    """Eq. (5) as a :class:`SecondOrderPlant`: ``w = (x1, x2)``, force on mass 2.

    Parameters
    ----------
    params : TwoDofParameters, optional
        Defaults to the paper's healthy system.
    """

    dof = 2
    output_names = ("x1", "x2")

    def __init__(self, params: TwoDofParameters | None = None):
        self.params = params if params is not None else TwoDofParameters()
        p = self.params
        inv_mass = np.array([1.0 / p.m1, 1.0 / p.m2])
        self._stiffness = sp.csr_matrix(-inv_mass[:, None] * p.stiffness_matrix)
        self._damping = sp.csr_matrix(-inv_mass[:, None] * p.damping_matrix)
        self._input = np.array([0.0, 1.0 / p.m2])
        self._output = np.eye(2)


@dataclass(frozen=True)
class TwoDofHopfPoint:
    """One real Hopf point of Eq. (7) at a given ``b``.

    Attributes
    ----------
    a, b : float
        The gains at the point.
    frequency : float
        ``omega = sqrt(-phi)`` (rad per unit time).
    bounds_stable_region : bool
        True when the other two eigenvalues are in the open left half-plane,
        i.e. the point lies on the boundary of the region where the origin is stable.
    """

    a: float
    b: float
    frequency: float
    bounds_stable_region: bool


def _quadratic_in_phi(b, k1, k2, m1, m2, c1, c2):
    """Coefficients ``(qa, qb, qc)`` of Eq. (7) in ``phi``, plus ``alpha, delta, p2``."""
    p3 = m1 * c2 + m2 * (c1 + c2)
    alpha = c2 / p3
    delta = ((c1 + c2) * b - k1 * c2 - k2 * c1) / p3
    p2 = m2 * k1 + (m1 + m2) * k2 - m1 * b + c1 * c2
    qa = m1 * m2
    qb = p2 - k2 / alpha
    qc = k1 * k2 - (k1 + k2) * b + k2 * delta / alpha
    return qa, qb, qc, alpha, delta, p2, p3


def hopf_a_and_sensitivity(b, k1, k2, m1=1.0, m2=1.0, c1=1.0, c2=1.0):
    """Primary Hopf branch ``a = g(b, k1, k2)`` and ``(dg/dk1, dg/dk2)``, broadcasting.

    The array form used by the batched fits (any broadcastable shapes; no
    validation). Where the primary root ``phi_-`` is not negative (no real
    Hopf frequency) all three outputs are NaN.

    Returns
    -------
    a, dg_dk1, dg_dk2 : ndarray
    """
    qa, qb, qc, alpha, delta, p2, p3 = _quadratic_in_phi(b, k1, k2, m1, m2, c1, c2)
    disc = qb * qb - 4.0 * qa * qc
    with np.errstate(invalid="ignore"):
        phi = (-qb - np.sqrt(disc)) / (2.0 * qa)
    phi = np.where(phi < 0.0, phi, np.nan)
    a = (phi - delta) / alpha
    # implicit differentiation of F = m1 m2 phi^2 + p2 phi + p0 with phi = phi(a, k)
    dF_dphi = 2.0 * qa * phi + p2
    dF_da = dF_dphi * alpha - k2
    dF_dk1 = dF_dphi * (-c2 / p3) + m2 * phi + (k2 - b)
    dF_dk2 = dF_dphi * (-c1 / p3) + (m1 + m2) * phi + (k1 - b - a)
    return a, -dF_dk1 / dF_da, -dF_dk2 / dF_da


def _unpack(params: TwoDofParameters):
    return params.k1, params.k2, params.m1, params.m2, params.c1, params.c2


def _as_b(b) -> np.ndarray:
    try:
        b_arr = np.asarray(b, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"b must be a real number or array of them, got {b!r}") from None
    if not np.all(np.isfinite(b_arr)):
        raise ParameterError(f"b must be finite, got {b!r}")
    return b_arr


def _scalar_or_array(values, b):
    return float(values) if np.ndim(b) == 0 else values


def hopf_boundary_a(b, params: TwoDofParameters | None = None):
    """``a`` on the primary Hopf branch of Eq. (7) for each ``b`` (NaN where none).

    Parameters
    ----------
    b : float or array_like
        Gain on ``x2``.
    params : TwoDofParameters, optional
        The structure (paper's healthy system by default).

    Returns
    -------
    float or ndarray
        Same shape as ``b``. All real Hopf branches are in :func:`hopf_points`.

    Raises
    ------
    ParameterError
        If ``b`` is not finite.
    """
    params = params if params is not None else TwoDofParameters()
    b_arr = _as_b(b)
    a, _, _ = hopf_a_and_sensitivity(b_arr, *_unpack(params))
    return _scalar_or_array(a, b)


def hopf_sensitivity(b, params: TwoDofParameters | None = None):
    """``(dg/dk1, dg/dk2)`` of the primary Hopf branch (Eq. (8), Figs. 6-7)."""
    params = params if params is not None else TwoDofParameters()
    b_arr = _as_b(b)
    _, d1, d2 = hopf_a_and_sensitivity(b_arr, *_unpack(params))
    return _scalar_or_array(d1, b), _scalar_or_array(d2, b)


def hopf_points(b: float, params: TwoDofParameters | None = None) -> tuple[TwoDofHopfPoint, ...]:
    """All real Hopf points of Eq. (7) at ``b`` (both roots in ``phi``), ascending in ``a``.

    Each root with ``phi < 0`` gives ``omega = sqrt(-phi)``; the eigenvalues of
    the closed-loop Jacobian then tell whether the other pair is stable.
    """
    params = params if params is not None else TwoDofParameters()
    b = require_real("b", b)
    qa, qb, qc, alpha, delta, _, _ = _quadratic_in_phi(b, *_unpack(params))
    disc = qb * qb - 4.0 * qa * qc
    if disc < 0:
        return ()
    points = []
    for phi in sorted({(-qb - np.sqrt(disc)) / (2 * qa), (-qb + np.sqrt(disc)) / (2 * qa)}):
        if phi >= 0:
            continue
        a = (phi - delta) / alpha
        omega = float(np.sqrt(-phi))
        eigs = np.linalg.eigvals(closed_loop_jacobian(params, a, b))
        others = eigs[np.argsort(np.abs(np.abs(eigs.imag) - omega) + np.abs(eigs.real))[2:]]
        scale = max(1.0, float(np.max(np.abs(eigs))))
        points.append(TwoDofHopfPoint(a=float(a), b=b, frequency=omega,
                                      bounds_stable_region=bool(
                                          np.all(others.real < -STABLE_MARGIN * scale))))
    return tuple(sorted(points, key=lambda p: p.a))


def pitchfork_boundary_a(b, params: TwoDofParameters | None = None):
    """``a`` on the pitchfork boundary of Eq. (6): ``det`` of the stiffness part is zero.

    ``(k1 + k2)(k2 - b) - k2 (k2 + a) = 0``  =>  ``a = k1 - (k1 + k2) b / k2``
    (the masses cancel).
    """
    params = params if params is not None else TwoDofParameters()
    b_arr = _as_b(b)
    return _scalar_or_array(params.k1 - (params.k1 + params.k2) * b_arr / params.k2, b)


def pitchfork_sensitivity(b, params: TwoDofParameters | None = None):
    """``(dg/dk1, dg/dk2)`` of the pitchfork boundary: ``(1 - b/k2, k1 b / k2^2)``."""
    params = params if params is not None else TwoDofParameters()
    b_arr = _as_b(b)
    d1 = 1.0 - b_arr / params.k2
    d2 = params.k1 * b_arr / params.k2 ** 2
    return _scalar_or_array(d1, b), _scalar_or_array(d2, b)


def closed_loop_jacobian(params: TwoDofParameters, a: float, b: float) -> np.ndarray:
    """``A + B G`` of Section 2.2 (the Jacobian of Eq. (5) at the origin)."""
    model = TwoDofModel(params)
    gains = np.array([require_real("a", a), require_real("b", b)])
    feedback = np.outer(model.input_matrix(), gains @ model.output_matrix_state())
    return model.state_matrix() + feedback
