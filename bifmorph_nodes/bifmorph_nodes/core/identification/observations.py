"""Measured boundary points as the fits take them: ``a`` at fixed ``b`` with its sigma."""
from __future__ import annotations

import math
from dataclasses import dataclass

from scipy import stats

from ..validation import ParameterError, require_positive, require_range, require_real

#: Confidence of a bracket that states none (``as_observations``' default): the sweep's
#: default ``SweepConfig.confidence_level``.
NOMINAL_CONFIDENCE = 0.95


#: Largest normal quantile an interval's confidence may claim (that of
#: :data:`NOMINAL_CONFIDENCE`, 1.96): see :meth:`BoundaryObservation.from_interval`.
MAX_INTERVAL_Z = float(stats.norm.isf((1.0 - NOMINAL_CONFIDENCE) / 2))


@dataclass(frozen=True)
class BoundaryObservation:
    """One measured boundary point: ``a`` at fixed ``b`` with its standard deviation.

    Parameters
    ----------
    a, b : float
        Gains at the measured bifurcation point.
    sigma : float
        Standard deviation of ``a`` (> 0).
    amplitude, amplitude_sigma : float
        Limit-cycle amplitude at the point and its standard deviation (NaN if
        not measured; not used by the fits yet).
    confirmed : bool
        False when the sweep's confirmation past the bracket disagreed with it
        (e.g. under sensor noise). The point is still used with its sigma; the
        estimate is flagged (:func:`flag_unconfirmed`).
    """

    a: float
    b: float
    sigma: float
    amplitude: float = math.nan
    amplitude_sigma: float = math.nan
    confirmed: bool = True

    def __post_init__(self):
        object.__setattr__(self, "a", require_real("a", self.a))
        object.__setattr__(self, "b", require_real("b", self.b))
        object.__setattr__(self, "sigma", require_positive("sigma", self.sigma))
        object.__setattr__(self, "confirmed", bool(self.confirmed))

    @classmethod
    def from_interval(cls, a: float, b: float, lower: float, upper: float,
                      confidence: float = NOMINAL_CONFIDENCE, **extra) -> "BoundaryObservation":
        """From a bracket ``[lower, upper]`` on ``a`` that holds the onset with ``confidence``.

        ``sigma = (upper - lower) / (2 z)`` with ``z`` the normal quantile of
        ``confidence``, but ``z`` at most :data:`MAX_INTERVAL_Z` (that of 95 %).
        Why the cap: a sweep publishes only brackets at least as sure as its
        configured level (0.95), and their confidence is the probability that
        the signs of the growth rates at both ends are right. Far past that
        level it approaches 1 (exactly 1 when both ends are many errors from
        zero), which says the onset is surely *inside* the bracket, not that it
        is known better than the bracket's width: the uncapped normal model
        would give ``sigma -> 0`` (a confidence an ulp below 1 gave a sigma
        4x smaller than one of 0.95, and exactly 1 was refused). The bracket's
        width (the sweep's tolerance) then bounds the onset; with the cap its
        sigma is that of a nominal 95 % interval, ``width / 3.92``, for every
        confident point, continuously in the confidence (below 0.95 the normal
        quantile applies). The uniform distribution on the bracket,
        ``width / sqrt(12)`` (13 % larger), would be the other choice; the
        nominal interval is what the sweep was configured to deliver and what
        the detector already assumed for out-of-range confidences.

        ``confidence`` NaN means the bracket states none (the ramp strategy:
        slow passage biases it, it is not random) and gets the same capped
        sigma. Otherwise it must lie in (0, 1].
        """
        confidence = require_real("confidence", confidence, finite=False)
        if not math.isnan(confidence):
            confidence = require_range("confidence", confidence, 0.0, 1.0, low_open=True)
        lower, upper = require_real("a_lower", lower), require_real("a_upper", upper)
        if not upper > lower:
            raise ParameterError(f"a_upper must exceed a_lower, got [{lower:g}, {upper:g}]")
        # from the tail: 0.5 + confidence / 2 rounds to 1 near 1
        z = (MAX_INTERVAL_Z if math.isnan(confidence)
             else min(float(stats.norm.isf((1.0 - confidence) / 2)), MAX_INTERVAL_Z))
        return cls(a=a, b=b, sigma=(upper - lower) / (2 * z), **extra)


def point_list(points, name: str = "points") -> list:
    """``points`` as a non-empty list (``ParameterError`` naming ``name`` otherwise)."""
    try:
        items = list(points)
    except TypeError:
        raise ParameterError(f"{name} must be a sequence of boundary points, got {points!r}") \
            from None
    if not items:
        raise ParameterError(f"{name} must not be empty")
    return items


def as_observations(points, name: str = "points") -> tuple[BoundaryObservation, ...]:
    """Convert measured points to :class:`BoundaryObservation` records.

    The one rule every consumer (detector, ``bifmorph identify``, ``bifmorph
    bag analyze``) applies to a published point. Accepts observations, or
    objects with ``a``, ``b`` and either ``interval`` (``(a_lower,
    a_upper)``, e.g. :class:`.boundary.BoundaryPoint`) or
    ``a_lower``/``a_upper`` (the BoundaryPoint message), with an optional
    ``confidence_level`` (default :data:`NOMINAL_CONFIDENCE`; 1 and NaN are
    accepted, see :meth:`BoundaryObservation.from_interval`), ``confirmed``
    (default true) and ``amplitude``. Other fields (``subcritical``, ...)
    are ignored.
    """
    items = point_list(points, name)
    out = []
    for i, p in enumerate(items):
        if isinstance(p, BoundaryObservation):
            out.append(p)
            continue
        if not (hasattr(p, "a") and hasattr(p, "b")):
            raise ParameterError(f"{name}[{i}] must have a and b, got {p!r}")
        if hasattr(p, "interval"):
            lower, upper = p.interval
        elif hasattr(p, "a_lower") and hasattr(p, "a_upper"):
            lower, upper = p.a_lower, p.a_upper
        else:
            raise ParameterError(f"{name}[{i}] has no interval on a (interval or a_lower/a_upper)")
        # JSON writes NaN as null (e.g. a ramp point's confidence or amplitude)
        confidence = getattr(p, "confidence_level", NOMINAL_CONFIDENCE)
        amplitude = getattr(p, "amplitude", None)
        try:
            out.append(BoundaryObservation.from_interval(
                p.a, p.b, lower, upper, math.nan if confidence is None else confidence,
                amplitude=math.nan if amplitude is None else float(amplitude),
                confirmed=getattr(p, "confirmed", True)))
        except (TypeError, ValueError) as exc:  # ParameterError, or a non-number amplitude
            raise ParameterError(f"{name}[{i}]: {exc}") from None
    return tuple(out)
