"""Hit/miss probability of detection in the style of MIL-HDBK-1823A.

``POD(a) = F(beta0 + beta1 g(a))``: a binomial GLM with a ``'logit'`` or
``'probit'`` link ``F^-1`` on the size ``a`` (here the damage level) or its
logarithm, fitted by maximum likelihood (Fisher scoring; for these links the
score equations are the likelihood's). ``a90`` solves ``POD = 0.9``.
``a90/95`` is where the one-sided 95 % lower confidence bound of the curve
reaches 0.9, the bound by the Wald method on the linear predictor
(MIL-HDBK-1823A, 'Wald' confidence bounds: ``eta(a) - z_0.95 sd(eta(a))``
with the covariance from the inverse Fisher information). Both have closed
forms: ``a90/95`` is the larger root of a quadratic.

Data that a threshold separates (every miss smaller than every hit) have no
maximum-likelihood fit: the fit says so (``status = 'separated'``) and gives
the bracket instead of a number.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy import stats

from ...core.validation import ConvergenceError, ParameterError, require_choice

LINKS = ("logit", "probit")
SCALES = ("linear", "log")
#: The POD level of a90 (MIL-HDBK-1823A).
POD_TARGET = 0.9
#: One-sided confidence of a90/95.
CONFIDENCE = 0.95
#: Fisher scoring: iterations and the relative step at which it has converged.
MAX_ITERATIONS = 100
STEP_TOLERANCE = 1e-10


@dataclass(frozen=True)
class PodFit:
    """A fitted hit/miss POD curve.

    Attributes
    ----------
    link, scale : str
    intercept, slope : float
        ``beta0``, ``beta1`` on ``g(a)`` (``a`` or ``log a``).
    covariance : tuple of tuple of float
        2x2 inverse Fisher information of ``(beta0, beta1)``.
    n, hits : int
    a50, a90, a90_95 : float
        In units of ``a``; ``a90_95`` is inf when the slope is not significant.
    status : {'ok', 'separated', 'degenerate', 'no increase'}
    message : str
    """

    link: str
    scale: str
    intercept: float
    slope: float
    covariance: tuple[tuple[float, float], tuple[float, float]]
    n: int
    hits: int
    a50: float
    a90: float
    a90_95: float
    status: str
    message: str

    def _g(self, a):
        a = np.asarray(a, dtype=float)
        return np.log(a) if self.scale == "log" else a

    def pod(self, a) -> np.ndarray:
        """The fitted POD at sizes ``a``."""
        return _cdf(self.link, self.intercept + self.slope * self._g(a))

    def pod_lower(self, a) -> np.ndarray:
        """The one-sided 95 % lower (Wald) bound of the POD at sizes ``a``."""
        g = self._g(a)
        (c00, c01), (_, c11) = self.covariance
        sd = np.sqrt(np.maximum(c00 + 2 * c01 * g + c11 * g * g, 0.0))
        z = stats.norm.ppf(CONFIDENCE)
        return _cdf(self.link, self.intercept + self.slope * g - z * sd)

    def to_dict(self) -> dict:
        return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                for k, v in asdict(self).items()}


def _cdf(link: str, eta):
    return stats.norm.cdf(eta) if link == "probit" else 1.0 / (1.0 + np.exp(-np.asarray(eta)))


def _quantile(link: str, p: float) -> float:
    return float(stats.norm.ppf(p) if link == "probit" else math.log(p / (1 - p)))


def _density(link: str, eta):
    if link == "probit":
        return stats.norm.pdf(eta)
    mu = _cdf(link, eta)
    return mu * (1 - mu)


def fit_pod(sizes, hits, *, link: str = "logit", scale: str = "linear") -> PodFit:
    """Maximum-likelihood hit/miss POD curve, its a90 and a90/95.

    Parameters
    ----------
    sizes : sequence of float
        Flaw sizes (levels); must be > 0 for ``scale='log'``.
    hits : sequence of bool
        Whether each was detected.
    link : {'logit', 'probit'}
    scale : {'linear', 'log'}

    Raises
    ------
    ConvergenceError
        When Fisher scoring does not converge on data that are not separated.
    """
    require_choice("link", link, LINKS)
    require_choice("scale", scale, SCALES)
    a = np.asarray(sizes, dtype=float)
    y = np.asarray(hits, dtype=bool)
    if a.shape != y.shape or a.ndim != 1 or not np.all(np.isfinite(a)):
        raise ParameterError(f"sizes and hits must be equal-length 1-D sequences of finite "
                             f"numbers, got shapes {a.shape} and {y.shape}")
    if scale == "log" and np.any(a <= 0):
        raise ParameterError("sizes must be > 0 for scale='log'")
    nan2 = ((math.nan, math.nan), (math.nan, math.nan))
    n, k = int(a.size), int(y.sum())

    def unfitted(status, message, a90=math.nan):
        return PodFit(link, scale, math.nan, math.nan, nan2, n, k, math.nan, a90, math.nan,
                      status, message)

    if n < 2 or k in (0, n):
        return unfitted("degenerate", f"{k} hits of {n}: no curve can be fitted")
    if a[~y].max() < a[y].min():
        return unfitted("separated", f"every size >= {a[y].min():.4g} was hit and every "
                        f"size <= {a[~y].max():.4g} missed: a90 lies between them")
    g = np.log(a) if scale == "log" else a
    x = np.column_stack([np.ones(n), g])
    beta = np.zeros(2)
    for _ in range(MAX_ITERATIONS):
        eta = x @ beta
        mu = np.clip(_cdf(link, eta), 1e-300, 1 - 1e-16)
        d = np.maximum(_density(link, eta), 1e-300)
        w = d * d / (mu * (1 - mu))
        info = x.T @ (w[:, None] * x)
        step = np.linalg.solve(info, x.T @ ((y - mu) * d / (mu * (1 - mu))))
        beta = beta + step
        if np.max(np.abs(step)) <= STEP_TOLERANCE * (1 + np.max(np.abs(beta))):
            break
    else:
        raise ConvergenceError(f"the POD fit did not converge in {MAX_ITERATIONS} iterations")
    eta = x @ beta
    mu = _cdf(link, eta)
    d = _density(link, eta)
    cov = np.linalg.inv(x.T @ ((d * d / (mu * (1 - mu)))[:, None] * x))
    b0, b1 = float(beta[0]), float(beta[1])
    covariance = ((float(cov[0, 0]), float(cov[0, 1])), (float(cov[1, 0]), float(cov[1, 1])))
    back = math.exp if scale == "log" else float
    if not b1 > 0:
        return PodFit(link, scale, b0, b1, covariance, n, k, math.nan, math.nan, math.nan,
                      "no increase", f"the fitted POD does not increase with size "
                      f"(slope {b1:.3g})")
    q = _quantile(link, POD_TARGET)
    a50 = back(-b0 / b1)
    a90 = back((q - b0) / b1)
    a90_95 = back(_lower_bound_crossing(b0 - q, b1, cov))
    message = (f"a90 = {a90:.4g}, a90/95 = {a90_95:.4g} ({link} on {scale} size, "
               f"{k} hits of {n}, Wald 95 % lower bound)")
    return PodFit(link, scale, b0, b1, covariance, n, k, a50, a90, a90_95, "ok", message)


def _lower_bound_crossing(c: float, b1: float, cov: np.ndarray) -> float:
    """The g where ``c + b1 g - z sd(eta(g)) = 0`` (the larger root; inf if none).

    Squaring ``c + b1 g = z sqrt(c00 + 2 c01 g + c11 g^2)`` gives a quadratic in
    ``g``; the root wanted has ``c + b1 g >= 0``, the larger one.
    """
    z2 = stats.norm.ppf(CONFIDENCE) ** 2
    qa = b1 * b1 - z2 * cov[1, 1]
    qb = 2 * (c * b1 - z2 * cov[0, 1])
    qc = c * c - z2 * cov[0, 0]
    disc = qb * qb - 4 * qa * qc
    if not qa > 0 or disc < 0:  # the slope is not significant: the bound never reaches 0.9
        return math.inf
    return float((-qb + math.sqrt(disc)) / (2 * qa))
