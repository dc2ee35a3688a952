"""Measured boundary points as the fits take them: ``a`` at fixed ``b`` with its sigma.

:class:`BoundaryObservation` is a point of the paper's single station;
:class:`StationObservation` adds its station and kind (issue 15) and the
features read after it. Records and the rules that read points into them only:
the models that predict the points are elsewhere (:mod:`.station_predictions`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from numbers import Real
from statistics import NormalDist

from ..validation import (
    ParameterError,
    require_choice,
    require_positive,
    require_range,
    require_real,
)

#: Confidence of a bracket that states none (``as_observations``' default): the sweep's
#: default ``SweepConfig.confidence_level``.
NOMINAL_CONFIDENCE = 0.95


#: Largest normal quantile an interval's confidence may claim (that of
#: :data:`NOMINAL_CONFIDENCE`, 1.96): see :meth:`BoundaryObservation.from_interval`.
MAX_INTERVAL_Z = -NormalDist().inv_cdf((1.0 - NOMINAL_CONFIDENCE) / 2)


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
        z = (MAX_INTERVAL_Z if math.isnan(confidence) or confidence >= NOMINAL_CONFIDENCE
             else -NormalDist().inv_cdf((1.0 - confidence) / 2))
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
    return _records(points, name, BoundaryObservation, _boundary_observation)


def _records(points, name: str, record_type: type, convert) -> tuple:
    """``points`` as ``record_type`` records: those that are already kept, the others
    made by ``convert(point, where)``, ``where`` (e.g. ``points[2]``) naming it in errors."""
    return tuple(p if isinstance(p, record_type) else convert(p, f"{name}[{i}]")
                 for i, p in enumerate(point_list(points, name)))


def _boundary_observation(p, where: str) -> BoundaryObservation:
    """One point read by :func:`as_observations`' rule."""
    if not (hasattr(p, "a") and hasattr(p, "b")):
        raise ParameterError(f"{where} must have a and b, got {p!r}")
    if hasattr(p, "interval"):
        lower, upper = p.interval
    elif hasattr(p, "a_lower") and hasattr(p, "a_upper"):
        lower, upper = p.a_lower, p.a_upper
    else:
        raise ParameterError(f"{where} has no interval on a (interval or a_lower/a_upper)")
    # JSON writes NaN as null (e.g. a ramp point's confidence or amplitude)
    confidence = getattr(p, "confidence_level", NOMINAL_CONFIDENCE)
    amplitude = getattr(p, "amplitude", None)
    try:
        return BoundaryObservation.from_interval(
            p.a, p.b, lower, upper, math.nan if confidence is None else confidence,
            amplitude=math.nan if amplitude is None else float(amplitude),
            confirmed=getattr(p, "confirmed", True))
    except (TypeError, ValueError) as exc:  # ParameterError, or a non-number amplitude
        raise ParameterError(f"{where}: {exc}") from None


#: Boundary kinds a station observation can have.
OBSERVATION_KINDS = ("hopf", "pitchfork")
#: Station of a point that names none: the paper's x_s = x_a = 1/2 (bags from before stations).
DEFAULT_STATION = 0.5
#: Kind of a point that names none: every point before stations was a Hopf point.
DEFAULT_KIND = "hopf"


@dataclass(frozen=True)
class StationObservation:
    """One measured boundary point of one station.

    Parameters
    ----------
    station : float
        Position ``x`` of the collocated sensor/actuator, in (0, 1).
    kind : {'hopf', 'pitchfork'}
    a, b : float
        Gains at the measured point.
    sigma : float
        Standard deviation of ``a`` (> 0).
    confirmed : bool
        False when the sweep's confirmation disagreed with the bracket.
    amplitude, frequency : float
        The post-bifurcation features the sweep read at the point (NaN: not
        measured): the amplitude of the cycle it jumped to and the critical
        mode's frequency (:mod:`.cycle_features`; the damage map takes them
        where they carry information).
    """

    station: float
    kind: str
    a: float
    b: float
    sigma: float
    confirmed: bool = True
    amplitude: float = math.nan
    frequency: float = math.nan

    def __post_init__(self):
        require_range("station", self.station, 0.0, 1.0, low_open=True, high_open=True)
        require_choice("kind", self.kind, OBSERVATION_KINDS)
        object.__setattr__(self, "a", require_real("a", self.a))
        object.__setattr__(self, "b", require_real("b", self.b))
        object.__setattr__(self, "sigma", require_positive("sigma", self.sigma))
        object.__setattr__(self, "confirmed", bool(self.confirmed))
        for name in ("amplitude", "frequency"):
            object.__setattr__(self, name, require_real(name, getattr(self, name), finite=False))


def station_observations(points, name: str = "points") -> tuple[StationObservation, ...]:
    """Measured points as :class:`StationObservation` records.

    Accepts :class:`StationObservation` objects, or anything
    :func:`.observations.as_observations` accepts (its rule turns the
    bracket into ``sigma``), read with optional ``station`` (missing or None:
    :data:`DEFAULT_STATION`) and ``kind`` (missing or empty: :data:`DEFAULT_KIND`;
    case-insensitive) attributes: old points and messages mean a Hopf point at
    x = 1/2. ``amplitude`` and ``frequency`` are kept where they were
    measured, else NaN: missing, None or not positive (a message's default 0;
    an onset frequency and a cycle's amplitude are > 0), and the amplitude of
    a point whose sweep saw no jump (``subcritical`` false: what it read while
    waiting, not a cycle's).
    """
    return _records(points, name, StationObservation, _station_observation)


def _station_observation(p, where: str) -> StationObservation:
    """One point read by :func:`station_observations`' rule."""
    base = p if isinstance(p, BoundaryObservation) else _boundary_observation(p, where)
    station = getattr(p, "station", None)
    kind = getattr(p, "kind", None) or DEFAULT_KIND
    frequency = _measured(getattr(p, "frequency", None))
    amplitude = _measured(base.amplitude) if getattr(p, "subcritical", True) else math.nan
    try:
        return StationObservation(
            station=DEFAULT_STATION if station is None else station,
            kind=kind.lower() if isinstance(kind, str) else kind, a=base.a, b=base.b,
            sigma=base.sigma, confirmed=base.confirmed,
            amplitude=amplitude, frequency=frequency)
    except ParameterError as exc:
        raise ParameterError(f"{where}: {exc}") from None


def _measured(value) -> float:
    """A feature's value, NaN unless a positive number (see :func:`station_observations`)."""
    if isinstance(value, Real) and not isinstance(value, bool) and value > 0:
        return float(value)
    return math.nan
