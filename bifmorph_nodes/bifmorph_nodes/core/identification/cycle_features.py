"""Post-bifurcation features as observations: where do amplitude and frequency add anything?

Issue 15, item 3 (the paper's Figs. 15-16 features). Besides ``a``, every
boundary point carries the limit-cycle amplitude the sweep reads past it and
the frequency of the critical mode it fitted there. :func:`predict_features`
gives the model's three features at one ``b`` (onset ``a`` and frequency on
the point's own loop, the settled cycle ``offset`` past it from
:func:`.analysis.limit_cycle.cycle_past`); :func:`feature_sensitivities`
their secant sensitivities to a one-section damage of ``level`` at each
candidate location (finite differences, cached per panel).

The rule (:func:`feature_enters`): a feature enters a fit only where
``|sensitivity * reference level| > k * sigma``, ``k`` =
:data:`.panel_fit.IDENTIFIABILITY_FACTOR` (3, the identifiability rule the
panel fit applies to ``a``). The noise model (:func:`feature_noise`), per
point:

- ``a``: the sweep's bracket of width ``tolerance * |a|`` as a nominal 95 %
  interval (:meth:`.observations.BoundaryObservation.from_interval`);
- amplitude: the reading error of the sweep's confirmation rule (three
  one-period peaks within 2 %: the reading minus the settled cycle, measured
  on the simulated transient, at least the rule's own band
  ``2 % / sqrt(3)``), the sensor noise, and ``dA/da`` times ``sigma_a``;
- frequency: the modal fit's error (:data:`FIT_FREQUENCY_ERROR`) and
  ``d omega / d a`` times ``sigma_a`` (the sweep fits the frequency at the
  bracket's unstable end, somewhere within the bracket).

Beyond ``a``: the ``sigma_a`` terms of amplitude and frequency are the
bracket's error of ``a`` itself, and much of their change under damage is
the change of ``a`` (both follow ``a`` along the healthy dependence
``dF/da``). What a feature adds to ``a`` is its decorrelated part
``F - (dF/da) a``: shift ``dF - (dF/da) da``, noise without the ``sigma_a``
term, independent of ``a``'s error. The rule and the Cramer-Rao gain of
:func:`feature_table` use that part (for ``a``, ``a`` itself).

Measured (m = 80, b = 0, station 1/2, the nodes' loop, 10 % on one section,
k = 3; ``feature_table`` at x = 1/8 ... 7/8, 16 min here): the amplitude is
0.06560 healthy and moves +0.31 % for x = 1/4, but the sweep's rule reads
0.06348 (-3.2 %: the jump's overshoot), so off the node it stays below
0.13 sigma; on the node (+10.8 %) it enters at 4.6 sigma, beside a at 390.
The frequency's raw shift for x = 1/4 (-0.045, 9.8 sigma) is 96 % that of
``a``; beyond ``a`` it is 1.4 sigma there, but 4.7-23 sigma at x = 3/8, 0.45,
5/8, 3/4, 7/8, where ``a`` is weakest (x = 0.45: ``a`` 1.0 sigma, frequency
14): one point's level sd at x = 0.45 goes from 0.099 (``a``) to 0.007.
"""
from __future__ import annotations

import cmath
import math
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np

from ..analysis.boundary import hopf_point
from ..analysis.criticality import DEFAULT_LAW
from ..analysis.limit_cycle import CYCLE_OFFSET, SWEEP_SETTLE_FRACTION, cycle_past
from ..analysis.stability import SampledLoop, require_loop, tracked_eigenvalue
from ..interrogation.config import DEFAULT_TOLERANCE
from ..loop.feedback import FeedbackLaw
from ..models.panel import PanelModel, PanelParameters, section_damage
from ..validation import ParameterError, require_positive, require_range, require_real
from .observations import MAX_INTERVAL_Z
from .panel_fit import IDENTIFIABILITY_FACTOR

#: The paper's healthy panel with its station at x = 1/2 (the default baseline).
PAPER_PANEL = PanelParameters()
#: The features, in table order.
FEATURES = ("a", "amplitude", "frequency")
#: The loop the nodes run (DESIGN.md: h = 0.0005, the plant's trapezoidal step per sample).
NODES_LOOP = SampledLoop(0.0005, hold="integrator")
#: Damage level of the sensitivities and of the rule's reference (issue 15: 10 % at x = 1/4).
REFERENCE_LEVEL = 0.10
#: Standard error of the sweep's modal-fit frequency (rad per time unit). Measured:
#: ``onset.estimate_modes`` on a 1.5-time-unit dwell 0.1 % past the b = 0 point
#: (m = 80, h = 0.0005) reports 0.0004-0.0012 with sensor noise 0 to 4e-5.
FIT_FREQUENCY_ERROR = 1.2e-3
#: Relative step of ``a`` for ``d omega / d a`` and ``dA / d a`` (within the bracket's scale).
SLOPE_STEP = 2e-3
#: The search bracket around a nearby onset, as fractions of ``|a|`` towards 0 and
#: away from it: damage lowers the stiffness, so one section of 30 % on the
#: station's node moves the onset ~30 % towards 0; off the node it moves < 1 %
#: either way (NOTES.md).
BRACKET_FRACTION = (0.4, 0.02)


@dataclass(frozen=True)
class PanelFeatures:
    """The model's features at one ``b``.

    Attributes
    ----------
    a : float
        The onset (Hopf point) on the loop.
    frequency : float
        The critical mode's frequency there (rad per time unit).
    amplitude : float
        ``max |w(x_s)|`` of the settled cycle ``offset`` past the onset.
    cycle_frequency : float
        The cycle's own frequency (zero crossings).
    sweep_reading : float
        What the sweep's confirmation rule reads on the way to that cycle.
    frequency_slope, amplitude_slope : float
        ``d omega / d a`` at the onset and ``dA / d a`` of the cycle.
    """

    a: float
    frequency: float
    amplitude: float
    cycle_frequency: float
    sweep_reading: float
    frequency_slope: float
    amplitude_slope: float

    def value(self, feature: str) -> float:
        return {"a": self.a, "amplitude": self.amplitude, "frequency": self.frequency}[feature]


def _require_law(law) -> FeedbackLaw:
    if not isinstance(law, FeedbackLaw):
        raise ParameterError(f"law must be a FeedbackLaw, got {law!r}")
    return law


@lru_cache(maxsize=256)
def _predict(params: PanelParameters, b: float, loop, law: FeedbackLaw, offset: float,
             a_guess: float | None) -> PanelFeatures:
    plant = PanelModel(params)
    if a_guess is None:
        point = hopf_point(plant, b, loop)
    else:
        toward_zero, away = BRACKET_FRACTION
        point = hopf_point(plant, b, loop, a_bracket=(a_guess * (1.0 - toward_zero),
                                                      a_guess * (1.0 + away)))
    cycle = cycle_past(plant, point, law, offset=offset)
    nearby = cycle_past(plant, point, law, offset=offset + SLOPE_STEP)
    step = point.a * SLOPE_STEP
    # the critical eigenvalue is lambda = i omega (continuous) or z = exp(i omega h) (sampled)
    near = (cmath.exp(1j * point.frequency * loop.period) if loop.sampled
            else complex(0.0, point.frequency))
    moved = tracked_eigenvalue(plant, point.a + step, b, near, loop)
    if not (cycle.settled and nearby.settled):
        raise ParameterError(f"the cycle past a = {point.a:.6g}, b = {b:g} did not settle")
    return PanelFeatures(point.a, point.frequency, cycle.amplitude, cycle.frequency,
                         cycle.sweep_reading, (moved.frequency - point.frequency) / step,
                         (nearby.amplitude - cycle.amplitude) / step)


def predict_features(params: PanelParameters, b: float = 0.0, *, loop=NODES_LOOP,
                     law: FeedbackLaw = DEFAULT_LAW, offset: float = CYCLE_OFFSET,
                     a_guess: float | None = None) -> PanelFeatures:
    """The features of one panel at ``b`` (cached per arguments).

    Parameters
    ----------
    params : PanelParameters
        The panel, damage included (x_s = x_a: the station).
    b : float
    loop : ContinuousLoop or SampledLoop
        Default the nodes' loop (:data:`NODES_LOOP`).
    law : FeedbackLaw
        The nonlinear design (default :data:`.criticality.DEFAULT_LAW`).
    offset : float
        Where past the onset the cycle is measured (fraction of ``|a|``).
    a_guess : float, optional
        A nearby onset (e.g. the healthy one): the Hopf point is bracketed
        around it instead of scanned from a = 0 (several times faster).

    Raises
    ------
    ParameterError
        For bad arguments, or a cycle that does not settle.
    ConvergenceError
        If there is no Hopf point or no bounded cycle.
    """
    if not isinstance(params, PanelParameters):
        raise ParameterError(f"params must be PanelParameters, got {params!r}")
    b = require_real("b", b)
    offset = require_range("offset", offset, 0.0, 0.5, low_open=True)
    a_guess = None if a_guess is None else require_real("a_guess", a_guess)
    return _predict(params, b, require_loop(loop), _require_law(law), offset, a_guess)


@dataclass(frozen=True)
class FeatureNoise:
    """Standard deviations of the three features of one point (see the module docstring).

    ``amplitude`` and ``frequency`` are those of the measured values;
    ``beyond_a`` those of their parts independent of ``a`` (no ``sigma_a``
    term; for ``a``, ``sigma_a``).
    """

    a: float
    amplitude: float
    frequency: float
    beyond_a: dict

    def value(self, feature: str) -> float:
        return getattr(self, feature)


def feature_noise(features: PanelFeatures, *, tolerance: float = DEFAULT_TOLERANCE,
                  sensor_noise: float = 0.0,
                  fit_frequency_error: float = FIT_FREQUENCY_ERROR) -> FeatureNoise:
    """The noise model of one point's features (module docstring).

    Parameters
    ----------
    features : PanelFeatures
    tolerance : float
        The sweep's relative bracket width (``SweepConfig.tolerance``).
    sensor_noise : float
        Standard deviation of the displacement sensor's white noise (>= 0).
    fit_frequency_error : float
        Standard error of the modal fit's frequency.
    """
    tolerance = require_positive("tolerance", tolerance)
    sensor_noise = require_positive("sensor_noise", sensor_noise, allow_zero=True)
    fit_frequency_error = require_positive("fit_frequency_error", fit_frequency_error,
                                           allow_zero=True)
    sigma_a = tolerance * abs(features.a) / (2.0 * MAX_INTERVAL_Z)
    reading = abs(features.sweep_reading - features.amplitude)
    if not math.isfinite(reading):
        reading = math.inf  # the rule never reads a settled amplitude: no feature
    reading = max(reading, SWEEP_SETTLE_FRACTION / math.sqrt(3.0) * features.amplitude)
    amplitude = math.hypot(reading, sensor_noise)
    return FeatureNoise(sigma_a, math.hypot(amplitude, features.amplitude_slope * sigma_a),
                        math.hypot(fit_frequency_error, features.frequency_slope * sigma_a),
                        {"a": sigma_a, "amplitude": amplitude,
                         "frequency": fit_frequency_error})


def feature_enters(shift: float, sigma: float, k: float = IDENTIFIABILITY_FACTOR) -> bool:
    """The rule: a feature is an observation where ``|sensitivity * level| > k * sigma``.

    ``shift`` is ``sensitivity * reference level`` (the feature's change for
    the reference damage).
    """
    k = require_positive("k", k)
    sigma = require_positive("sigma", sigma, allow_zero=True)
    return bool(abs(require_real("shift", shift)) > k * sigma)


@dataclass(frozen=True)
class FeatureRow:
    """One candidate location of :func:`feature_table`.

    Attributes
    ----------
    location : float
    shift, sigma : dict
        ``feature ->`` the change for the reference damage (sensitivity *
        level) and the healthy point's noise, of the measured values.
    shift_beyond_a, sigma_beyond_a : dict
        The same of the parts independent of ``a`` (module docstring; for
        ``a``, ``a`` itself).
    ratio : dict
        ``feature -> |shift_beyond_a| / sigma_beyond_a``.
    enters : dict
        ``feature -> feature_enters(shift_beyond_a, sigma_beyond_a, k)``.
    level_std : dict
        What the features add: the Cramer-Rao standard deviation of a
        one-damage level here from this point, ``"a"`` alone and
        ``"entered"`` with every feature that enters (the parts beyond ``a``
        have errors independent of ``a``'s): ``level / ratio`` per feature,
        combined as ``level / sqrt(sum ratio^2)``; inf where nothing enters.
    """

    location: float
    shift: dict
    sigma: dict
    shift_beyond_a: dict
    sigma_beyond_a: dict
    ratio: dict
    enters: dict
    level_std: dict


def feature_sensitivities(locations, *, baseline: PanelParameters = PAPER_PANEL,
                          b: float = 0.0, level: float = REFERENCE_LEVEL, loop=NODES_LOOP,
                          law: FeedbackLaw = DEFAULT_LAW) -> tuple[PanelFeatures, np.ndarray]:
    """Secant sensitivities ``(F(level) - F(0)) / level`` of every feature at each location.

    Returns
    -------
    (PanelFeatures, ndarray)
        The healthy features and an array ``(len(locations), 3)`` in
        :data:`FEATURES` order (per unit level).
    """
    level = require_range("level", level, 0.0, 1.0, low_open=True, high_open=True)
    locations = [require_range("location", x, 0.0, 1.0, low_open=True, high_open=True)
                 for x in locations]
    healthy = predict_features(baseline, b, loop=loop, law=law)
    rows = []
    for x in locations:
        damaged = predict_features(
            replace(baseline, damage=baseline.damage + (
                section_damage(x, level, baseline.sections),)),
            b, loop=loop, law=law, a_guess=healthy.a)
        rows.append([(damaged.value(f) - healthy.value(f)) / level for f in FEATURES])
    return healthy, np.array(rows)


def feature_table(locations, *, baseline: PanelParameters = PAPER_PANEL, b: float = 0.0,
                  level: float = REFERENCE_LEVEL, loop=NODES_LOOP,
                  law: FeedbackLaw = DEFAULT_LAW, k: float = IDENTIFIABILITY_FACTOR,
                  **noise) -> tuple[FeatureRow, ...]:
    """Sensitivity against noise of ``a``, amplitude and frequency at each candidate location.

    Parameters
    ----------
    locations : sequence of float
        Candidate damage locations (one section each).
    baseline, b, level, loop, law
        As :func:`feature_sensitivities`.
    k : float
        The rule's factor.
    **noise
        Passed to :func:`feature_noise` (``tolerance``, ``sensor_noise``, ...).
    """
    healthy, sensitivities = feature_sensitivities(locations, baseline=baseline, b=b,
                                                   level=level, loop=loop, law=law)
    sigma = feature_noise(healthy, **noise)
    rows = []
    slope = {"a": 0.0, "amplitude": healthy.amplitude_slope,
             "frequency": healthy.frequency_slope}
    for x, row in zip(locations, sensitivities, strict=True):
        shift = {f: float(s * level) for f, s in zip(FEATURES, row, strict=True)}
        beyond = {f: shift[f] - slope[f] * shift["a"] if f != "a" else shift["a"]
                  for f in FEATURES}
        own = sigma.beyond_a
        ratio = {f: abs(beyond[f]) / own[f] if own[f] > 0 else math.inf for f in FEATURES}
        enters = {f: feature_enters(beyond[f], own[f], k) for f in FEATURES}
        information = sum(ratio[f] ** 2 for f in FEATURES if enters[f])
        level_std = {"a": level / ratio["a"] if ratio["a"] > 0 else math.inf,
                     "entered": level / math.sqrt(information) if information else math.inf}
        rows.append(FeatureRow(float(x), shift, {f: sigma.value(f) for f in FEATURES}, beyond,
                               dict(own), ratio, enters, level_std))
    return tuple(rows)


#: The features a damage map can take beside ``a`` (:class:`FeatureModel`).
MAP_FEATURES = ("amplitude", "frequency")


@dataclass(frozen=True, eq=False)
class FeatureObservation:
    """One feature of one point as a linear observation of the levels, beyond ``a``.

    The observation is ``F - slope * a`` of the measured ``F`` and ``a``
    (the part of ``F`` independent of ``a``'s error, module docstring); the
    model predicts ``healthy + gradient @ levels``.

    Attributes
    ----------
    feature : str
        One of :data:`MAP_FEATURES`.
    healthy : float
        ``F0 - slope * a0`` of the healthy panel.
    slope : float
        ``dF / d a`` along the healthy dependence.
    gradient : ndarray (candidates,)
        ``d (F - slope * a) / d level_j``: secant sensitivities over the
        reference level (:func:`feature_sensitivities`).
    sigma : float
        Its standard deviation (``FeatureNoise.beyond_a``).
    entered_at : tuple of float
        Candidates where the rule :func:`feature_enters` holds; the feature is
        an observation only if this is not empty.
    """

    feature: str
    healthy: float
    slope: float
    gradient: np.ndarray
    sigma: float
    entered_at: tuple[float, ...]

    def observed(self, value: float, a: float) -> float:
        """The observation of a measured feature ``value`` at the measured ``a``."""
        return value - self.slope * a


class FeatureModel:
    """The post-bifurcation features of a station's Hopf points as observations of a map.

    For one ``(station, kind, b)`` it gives each of ``features`` as a
    :class:`FeatureObservation` over the candidates (cached). Pitchfork
    points have none: their onset frequency is 0 by definition, and under
    the supercritical design the sweep reads no settled branch.

    Parameters
    ----------
    baseline_params : PanelParameters
        The healthy panel (its station is replaced by each point's).
    candidate_locations : sequence of float
        The map's candidates (those of its :class:`.station_predictions.PanelBoundaryModel`).
    loop : ContinuousLoop or SampledLoop
        The points' loop.
    law : FeedbackLaw
        The sweep's nonlinear design (sets the cycle).
    features : sequence of str
        Which of :data:`MAP_FEATURES` to offer.
    level, k : float
        The rule's reference level and factor (:data:`REFERENCE_LEVEL`,
        :data:`.panel_fit.IDENTIFIABILITY_FACTOR`).
    sensor_noise, fit_frequency_error : float
        As :func:`feature_noise` (the frequency's error must be > 0: it weighs the
        observation).

    Notes
    -----
    Cost: one settled-cycle simulation per ``(station, b)`` and one per candidate
    (m = 8: ~5 s and ~3 s each here; m = 80: minutes each, module docstring).
    """

    def __init__(self, baseline_params: PanelParameters, candidate_locations, *,
                 loop=NODES_LOOP, law: FeedbackLaw = DEFAULT_LAW,
                 features=MAP_FEATURES, level: float = REFERENCE_LEVEL,
                 k: float = IDENTIFIABILITY_FACTOR, sensor_noise: float = 0.0,
                 fit_frequency_error: float = FIT_FREQUENCY_ERROR):
        if not isinstance(baseline_params, PanelParameters):
            raise ParameterError(
                f"baseline_params must be PanelParameters, got {baseline_params!r}")
        self.params = baseline_params
        self.locations = tuple(float(x) for x in candidate_locations)
        self.loop = require_loop(loop)
        self.law = _require_law(law)
        self.features = tuple(features)
        for name in self.features:
            if name not in MAP_FEATURES:
                raise ParameterError(f"features must be among {MAP_FEATURES}, got {name!r}")
        self.level = require_range("level", level, 0.0, 1.0, low_open=True, high_open=True)
        self.k = require_positive("k", k)
        self._noise = {
            "sensor_noise": require_positive("sensor_noise", sensor_noise, allow_zero=True),
            "fit_frequency_error": require_positive("fit_frequency_error", fit_frequency_error)}
        self._cache: dict = {}

    def observations(self, station: float, kind: str, b: float) -> dict:
        """``feature -> FeatureObservation`` of one point (empty for a pitchfork)."""
        if kind != "hopf" or not self.features:
            return {}
        key = (float(station), float(b))
        if key not in self._cache:
            self._cache[key] = self._solve(*key)
        return self._cache[key]

    def _solve(self, station: float, b: float) -> dict:
        baseline = replace(self.params, sensor_location=station, actuator_location=station)
        healthy, table = feature_sensitivities(self.locations, baseline=baseline, b=b,
                                               level=self.level, loop=self.loop, law=self.law)
        sigma = feature_noise(healthy, **self._noise).beyond_a
        slopes = {"amplitude": healthy.amplitude_slope, "frequency": healthy.frequency_slope}
        a_column = table[:, FEATURES.index("a")]
        out = {}
        for name in self.features:
            slope = slopes[name]
            gradient = table[:, FEATURES.index(name)] - slope * a_column
            entered = tuple(x for x, g in zip(self.locations, gradient, strict=True)
                            if feature_enters(g * self.level, sigma[name], self.k))
            out[name] = FeatureObservation(name, healthy.value(name) - slope * healthy.a,
                                           slope, gradient, sigma[name], entered)
        return out
