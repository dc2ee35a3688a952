"""Offline re-analysis of a recorded interrogation, without a ROS graph.

From the bag's messages (found by type, so any namespace works):

1. the recorded ``BoundaryPoint`` and ``DamageEstimate`` messages (what the
   live scheduler and detector published), and the detector's latest
   ``DamageMap`` when the bag holds one (shown, not re-run);
2. a re-detection of the boundary from the raw record: the ``SensorSample``
   stream is cut into probes at every ``FeedbackGains`` message with a kick
   (one dwell each: from the first sample whose recorded command carries
   those gains, else from the step they apply, minus the scheduler's
   ``settle``), the growth rate of each probe is estimated from ``w`` and
   ``w'`` with :func:`core.onset.estimate_modes` (the scheduler's own
   estimator), and for each ``b`` the sign change is bracketed between the
   stable and unstable probes nearest each other, ``a`` interpolated where
   the growth rate crosses zero;
3. :mod:`core.identification` re-run on the re-detected points, with the
   loop (``h``, ``x_s``, ``x_a``) the recorded points carry.

The result says whether recorded and re-detected points agree within their
intervals, and the estimates within their standard deviations
(:func:`compare_estimates`: level and location within :data:`AGREEMENT_K`
combined sigmas), naming what differs.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from ..core.validation import BifmorphError, ConvergenceError, ParameterError
from .reader import Bag

SENSOR_TYPE = "bifmorph_msgs/msg/SensorSample"
GAINS_TYPE = "bifmorph_msgs/msg/FeedbackGains"
BOUNDARY_TYPE = "bifmorph_msgs/msg/BoundaryPoint"
ESTIMATE_TYPE = "bifmorph_msgs/msg/DamageEstimate"
MAP_TYPE = "bifmorph_msgs/msg/DamageMap"
#: DamageEstimate.STATUS_OK / STATUS_FAILED (the bag is read without rclpy).
STATUS_OK, STATUS_FAILED = 0, 1
COMMAND_TYPE = "bifmorph_msgs/msg/ActuatorCommand"

#: Two estimates agree when level and location each differ by at most this many
#: combined standard deviations (``hypot`` of both; the two estimates come from the
#: same record, so their errors are correlated and the combined sigma is an upper
#: bound). 3 is the detector's own DETECTION_Z: a level difference the detector
#: would not call damage is not a disagreement; and two honest estimates with
#: independent normal errors differ by more in 0.27 % of cases (exit code 3 then).
AGREEMENT_K = 3.0
#: ``b`` values closer than this are the same sweep line.
B_MATCH = 1e-9
#: A probe needs at least this many samples in its window to be measured.
MIN_PROBE_SAMPLES = 50
#: A probe brackets the onset only if its growth rate is this many sigmas from 0.
SIGN_SIGMAS = 2.0


@dataclass(frozen=True)
class Probe:
    """One dwell re-measured from the record."""

    a: float
    b: float
    growth_rate: float
    error: float
    frequency: float
    samples: int


@dataclass(frozen=True)
class Point:
    """A boundary point: ``a`` at ``b`` with its interval ``[a_lower, a_upper]``.

    ``confirmed``: false when the sweep's confirmation disagreed with the
    recorded point's bracket; a re-detected point inherits it from the
    recorded point of its ``b`` (the same sweep line).
    """

    b: float
    a: float
    a_lower: float
    a_upper: float
    frequency: float = math.nan
    probes: int = 0
    confidence_level: float = math.nan
    confirmed: bool = True


@dataclass(frozen=True)
class PointComparison:
    b: float
    recorded: Point | None
    redetected: Point | None

    @property
    def agree(self) -> bool:
        """Both present and their intervals overlap."""
        r, d = self.recorded, self.redetected
        if r is None or d is None:
            return False
        slack = 1e-9 * max(abs(r.a), abs(d.a), 1.0)
        return max(r.a_lower, d.a_lower) <= min(r.a_upper, d.a_upper) + slack


@dataclass(frozen=True)
class EstimateSummary:
    """The fields of a damage estimate that are compared (:func:`compare_estimates`)."""

    method: str
    damage_detected: bool
    best_location: float
    best_location_std: float
    best_level: float
    best_level_std: float
    identifiable_set: tuple = ()
    points_used: int = 0
    summary: str = ""
    locations: tuple = ()
    levels: tuple = ()
    level_std: tuple = ()
    low_confidence: bool = False
    failed: bool = False
    reason: str = ""

    def level_at(self, location: float) -> tuple[float, float] | None:
        """(level, std) fitted at candidate ``location``; None if it is no candidate."""
        for x, level, std in zip(self.locations, self.levels, self.level_std, strict=False):
            if _same_location(x, location):
                return level, std
        if _same_location(self.best_location, location):
            return self.best_level, self.best_level_std
        return None


def _same_location(x: float, y: float) -> bool:
    # candidates are nodes k/m, the same numbers on every machine; NaN: model-less
    return abs(x - y) < 1e-9 or (math.isnan(x) and math.isnan(y))


@dataclass(frozen=True)
class EstimateAgreement:
    """Whether two estimates agree, and what differs (empty when they agree)."""

    differences: tuple[str, ...] = ()

    @property
    def agree(self) -> bool:
        return not self.differences


def compare_estimates(first: EstimateSummary, second: EstimateSummary,
                      names: tuple[str, str] = ("recorded", "re-detected"),
                      k: float = AGREEMENT_K) -> EstimateAgreement:
    """Agreement within the stated uncertainties; names every quantity that differs.

    - status: a failed estimate agrees with nothing;
    - the damage verdict must be the same;
    - level: at each estimate's best location (both fit every candidate), the
      two levels there differ by at most ``k`` combined sigmas
      (``hypot(std1, std2)``). Comparing at the same location matters: when
      the data do not resolve the location, the best levels of two different
      candidates are not the same quantity;
    - location (when both detect damage): the best locations differ by at
      most ``k`` combined location sigmas, or each lies in the other's
      identifiable set (the locations the other's data cannot tell apart).
    """
    n1, n2 = names
    failures = [f"{name} estimate failed: {e.reason}"
                for name, e in ((n1, first), (n2, second)) if e.failed]
    if failures:
        return EstimateAgreement(tuple(failures))
    if first.method != second.method:
        return EstimateAgreement((f"method: {n1} {first.method}, {n2} {second.method}",))
    differences = []
    if first.damage_detected != second.damage_detected:
        def verdict(e):
            return "damage detected" if e.damage_detected else "no damage"
        differences.append(f"damage verdict: {n1} {verdict(first)}, {n2} {verdict(second)}")
    where = [first.best_location]
    if not _same_location(first.best_location, second.best_location):
        where.append(second.best_location)
    pairs = [(f" at x = {x:.4f}" if math.isfinite(x) else "", first.level_at(x),
              second.level_at(x)) for x in where]
    pairs = [pair for pair in pairs if None not in pair]
    if not pairs:  # no per-location levels: only the best levels can be compared
        pairs = [(" (best, at different locations)", (first.best_level, first.best_level_std),
                  (second.best_level, second.best_level_std))]
    for at, (l1, s1), (l2, s2) in pairs:
        if math.isnan(l1) and math.isnan(l2):  # model-less without a calibration
            continue
        combined = math.hypot(s1, s2)
        if not abs(l1 - l2) <= k * combined:
            differences.append(
                f"level{at}: {n1} {l1:.4f} +- {s1:.4f}, {n2} {l2:.4f} +- {s2:.4f} (differ by "
                f"{abs(l1 - l2) / combined:.1f} combined sigmas > {k:g})")
    if first.damage_detected and second.damage_detected and math.isfinite(
            first.best_location) and math.isfinite(second.best_location):
        x1, x2 = first.best_location, second.best_location
        combined = math.hypot(first.best_location_std, second.best_location_std)
        close = abs(x1 - x2) <= k * combined
        in_sets = (any(_same_location(x1, v) for v in second.identifiable_set)
                   and any(_same_location(x2, v) for v in first.identifiable_set))
        if not (close or in_sets):
            differences.append(
                f"best location: {n1} x = {x1:.4f} +- {first.best_location_std:.4f}, {n2} "
                f"x = {x2:.4f} +- {second.best_location_std:.4f} (differ by "
                f"{abs(x1 - x2) / combined:.1f} combined sigmas > {k:g}, and not each in the "
                f"other's identifiable set)")
    return EstimateAgreement(tuple(differences))


@dataclass(frozen=True)
class AnalysisResult:
    """Recorded vs re-detected points and estimates; ``consistent`` is the verdict."""

    points: tuple
    probes: tuple
    recorded_estimate: EstimateSummary | None
    redetected_estimate: EstimateSummary | None
    notes: tuple = field(default_factory=tuple)
    #: The latest recorded damage map (:func:`map_summary`), None when the bag has none.
    recorded_map: dict | None = None

    @property
    def points_agree(self) -> bool:
        return all(p.agree for p in self.points)

    @property
    def estimate_agreement(self) -> EstimateAgreement | None:
        """Recorded vs re-detected estimate (None when one of them is missing)."""
        if self.recorded_estimate is None or self.redetected_estimate is None:
            return None
        return compare_estimates(self.recorded_estimate, self.redetected_estimate)

    @property
    def estimates_agree(self) -> bool | None:
        agreement = self.estimate_agreement
        return None if agreement is None else agreement.agree

    @property
    def consistent(self) -> bool:
        return self.points_agree and self.estimates_agree is not False

    def as_dict(self) -> dict:
        return {"consistent": self.consistent, "points_agree": self.points_agree,
                "estimates_agree": self.estimates_agree,
                "estimate_differences": (list(self.estimate_agreement.differences)
                                         if self.estimate_agreement else []),
                "points": [{**asdict(p), "agree": p.agree} for p in self.points],
                "probes": [asdict(p) for p in self.probes],
                "recorded_estimate": (asdict(self.recorded_estimate)
                                      if self.recorded_estimate else None),
                "redetected_estimate": (asdict(self.redetected_estimate)
                                        if self.redetected_estimate else None),
                "recorded_map": self.recorded_map,
                "notes": list(self.notes)}


# -- reading ---------------------------------------------------------------------------

@dataclass
class _Record:
    samples: list = field(default_factory=list)   # (step, sim_time, w, w', log_time)
    gains: list = field(default_factory=list)     # (log_time, message)
    answers: dict = field(default_factory=dict)   # step -> gains_sequence of its command
    points: dict = field(default_factory=dict)    # (scenario, b, index) -> message
    estimates: list = field(default_factory=list)
    maps: list = field(default_factory=list)


def _read(bag: Bag) -> _Record:
    record = _Record()
    for message in bag.messages(decode=True):
        m = message.decoded
        if message.type == SENSOR_TYPE:
            record.samples.append((m.step, m.sim_time, m.displacement, m.slope,
                                   message.log_time))
        elif message.type == GAINS_TYPE:
            record.gains.append((message.log_time, m))
        elif message.type == COMMAND_TYPE:
            record.answers[m.step] = m.gains_sequence
        elif message.type == BOUNDARY_TYPE:
            record.points[(m.scenario, m.b, m.index)] = m
        elif message.type == ESTIMATE_TYPE:
            record.estimates.append(m)
        elif message.type == MAP_TYPE:
            record.maps.append(m)
    return record


def map_summary(msg) -> dict:
    """The fields of a ``DamageMap`` message ``bag analyze`` shows (plain values)."""
    return {"failed": msg.status == STATUS_FAILED, "reason": msg.reason,
            "scenario": msg.scenario, "stations": list(msg.stations),
            "points_used": int(msg.points_used), "low_confidence": bool(msg.low_confidence),
            "damages": [{"location": d.location, "location_std": d.location_std,
                         "level": d.level, "level_std": d.level_std} for d in msg.damages],
            "summary": msg.summary}


# -- re-detection ----------------------------------------------------------------------

def measure_probes(samples: list, gains: list, *, settle: float, dwell: float = math.inf,
                   mode_band=(0.0, math.inf), answers: dict | None = None) -> list[Probe]:
    """Growth rate of every kicked dwell (see the module notes).

    ``answers`` maps a step to the ``gains_sequence`` its recorded command
    carries: a dwell then starts at the first sample answered with its gains,
    not at ``apply_from_step`` (a controller on loaded cores took gains up to
    ~1000 samples late, and a window from ``apply_from_step`` mixed two gains).
    """
    from ..core.analysis.onset import estimate_modes

    if not samples or not gains:
        return []
    order = np.argsort([s[0] for s in samples], kind="stable")
    data = np.array([samples[i][:4] for i in order], dtype=float)
    received = np.array([samples[i][4] for i in order])
    steps, times = data[:, 0], data[:, 1]
    sequences = np.array([(answers or {}).get(int(step), -1) for step in steps])
    starts = []
    for log_time, g in sorted(gains, key=lambda item: item[0]):
        from_step = getattr(g, "apply_from_step", 0)
        start = (int(np.searchsorted(steps, from_step)) if from_step
                 else int(np.searchsorted(received, log_time)))
        if answers:
            answered = np.flatnonzero(sequences[start:] == g.sequence)
            start = start + int(answered[0]) if answered.size else len(data)
        starts.append((start, g))
    probes = []
    for (start, g), (end, _) in zip(starts, starts[1:] + [(len(data), None)], strict=True):
        if not (g.enabled and g.kick_samples > 0) or end - start < MIN_PROBE_SAMPLES:
            continue
        # the scheduler's own window: ``dwell`` after ``settle`` (not what follows, e.g.
        # the growth to the limit cycle while it waits for the jump)
        first = start + int(np.searchsorted(times[start:end], times[start] + settle))
        last = first + int(np.searchsorted(times[first:end], times[first] + dwell))
        window = slice(first, min(end, last))
        t, y = times[window], data[window, 2:4]
        if t.size < MIN_PROBE_SAMPLES or not np.all(np.isfinite(y)):
            continue
        try:
            modes = estimate_modes(t, y, count=2, band=mode_band)
        except (ParameterError, ConvergenceError, np.linalg.LinAlgError, ValueError):
            continue
        if not modes:
            continue
        critical = max(modes, key=lambda mode: mode.growth_rate)
        probes.append(Probe(float(g.a), float(g.b), critical.growth_rate,
                            critical.growth_rate_error, critical.frequency, int(t.size)))
    return probes


def bracket(probes: list[Probe]) -> Point | None:
    """The boundary between the nearest stable and unstable probes of one ``b``."""
    # only probes whose sign is clear (the scheduler also needs a confident sign)
    clear = [p for p in probes if abs(p.growth_rate) > SIGN_SIGMAS * p.error]
    stable = [p for p in clear if p.growth_rate < 0]
    unstable = [p for p in clear if p.growth_rate > 0]
    if not stable or not unstable:
        return None
    low, high = min(((s, u) for s in stable for u in unstable),
                    key=lambda pair: abs(pair[0].a - pair[1].a))
    a = low.a - low.growth_rate * (high.a - low.a) / (high.growth_rate - low.growth_rate)
    weight = abs(low.growth_rate) / (abs(low.growth_rate) + abs(high.growth_rate))
    frequency = low.frequency + weight * (high.frequency - low.frequency)
    return Point(low.b, a, min(low.a, high.a), max(low.a, high.a), frequency, len(probes))


def redetect(probes: list[Probe]) -> list[Point]:
    """One point per ``b`` that has a sign change."""
    lines: dict[float, list[Probe]] = {}
    for probe in probes:
        key = next((b for b in lines if abs(b - probe.b) <= B_MATCH), probe.b)
        lines.setdefault(key, []).append(probe)
    points = [bracket(line) for _, line in sorted(lines.items())]
    return [p for p in points if p is not None]


# -- identification --------------------------------------------------------------------

def estimate_summary(estimate) -> EstimateSummary:
    """The compared fields of a ``DamageEstimate`` message or a ``DamageEstimateResult``.

    A message recorded before the status field existed counts as ``STATUS_OK``.
    """
    method = getattr(estimate, "method", "")
    if isinstance(method, int):
        method = ("model-based", "model-less")[method] if method in (0, 1) else str(method)
    return EstimateSummary(
        method=method, damage_detected=bool(estimate.damage_detected),
        best_location=float(estimate.best_location),
        best_location_std=float(estimate.best_location_std),
        best_level=float(estimate.best_level), best_level_std=float(estimate.best_level_std),
        identifiable_set=tuple(float(x) for x in estimate.identifiable_set),
        points_used=int(estimate.points_used), summary=str(estimate.summary),
        locations=tuple(float(x) for x in estimate.locations),
        levels=tuple(float(x) for x in estimate.levels),
        level_std=tuple(float(x) for x in estimate.level_std),
        low_confidence=bool(estimate.low_confidence),
        failed=getattr(estimate, "status", STATUS_OK) == STATUS_FAILED,
        reason=str(getattr(estimate, "reason", "")))


def reidentify(points: list[Point], recorded_points: list) -> EstimateSummary:
    """Model-based identification of the re-detected points, with the recorded loop.

    The points become observations by the rule every consumer uses
    (:func:`core.identification.as_observations`, :func:`~core.identification.flag_unconfirmed`).
    """
    from ..core.analysis.stability import SampledLoop
    from ..core.identification import as_observations, flag_unconfirmed, identify_panel_damage
    from ..core.models.panel import PanelParameters

    reference = recorded_points[0]
    params = PanelParameters(sensor_location=reference.sensor_location,
                             actuator_location=reference.actuator_location)
    loop = SampledLoop(period=reference.control_period)
    observations = as_observations([p for p in points if p.a_upper > p.a_lower],
                                   "re-detected points")
    return estimate_summary(flag_unconfirmed(identify_panel_damage(observations, params, loop),
                                             observations))


def analyze_bag(bag: Bag, *, settle: float | None = None,
                identify: bool | None = None) -> AnalysisResult:
    """Recorded vs re-detected boundary points and damage estimates (module notes).

    Parameters
    ----------
    bag : Bag
    settle : float, optional
        Time discarded after each gains change (tau); default the scheduler's.
    identify : bool, optional
        Re-run the identification on the re-detected points; by default only
        when the bag holds a recorded estimate to compare with (it costs
        seconds per ``b``).
    """
    from ..core.interrogation import SweepConfig

    defaults = SweepConfig()
    settle = defaults.settle if settle is None else settle
    record = _read(bag)
    notes = []
    probes = measure_probes(record.samples, record.gains, settle=settle,
                            dwell=defaults.dwell, mode_band=defaults.mode_band,
                            answers=record.answers)
    redetected = redetect(probes)
    recorded_msgs = sorted(record.points.values(), key=lambda m: (m.b, m.index))
    recorded = [Point(m.b, m.a, m.a_lower, m.a_upper, m.frequency,
                      confidence_level=m.confidence_level, confirmed=m.confirmed)
                for m in recorded_msgs]
    comparisons = []
    remaining = list(redetected)
    for point in recorded:
        match = next((p for p in remaining if abs(p.b - point.b) <= B_MATCH), None)
        if match is not None:
            remaining.remove(match)
            match = replace(match, confirmed=point.confirmed)
        comparisons.append(PointComparison(point.b, point, match))
        if not point.confirmed:
            notes.append(f"recorded point at b = {point.b:g} is unconfirmed (the sweep's "
                         f"confirmation disagreed with its bracket): estimates from that line "
                         f"are low confidence")
    comparisons += [PointComparison(p.b, None, p) for p in remaining]
    redetected = [c.redetected for c in comparisons if c.redetected is not None]
    if not record.samples:
        notes.append("no SensorSample messages: nothing to re-detect")
    if not recorded:
        notes.append("no BoundaryPoint messages recorded")
    # the latest model-based estimate (the one re-run here), else the latest of any method
    latest = sorted(record.estimates, key=lambda m: getattr(m, "method", 0) == 0)
    recorded_estimate = estimate_summary(latest[-1]) if latest else None
    redetected_estimate = None
    if recorded_estimate is not None and recorded_estimate.method != "model-based":
        notes.append(f"recorded estimate is {recorded_estimate.method}: its baseline is not "
                     f"in the bag, identification not re-run")
    elif not (identify if identify is not None else recorded_estimate is not None):
        notes.append("no DamageEstimate recorded: identification not re-run (--identify)")
    elif redetected and recorded_msgs:
        try:
            redetected_estimate = reidentify(redetected, recorded_msgs)
        except (BifmorphError, ValueError) as error:
            notes.append(f"identification of the re-detected points failed: {error}")
    return AnalysisResult(tuple(comparisons), tuple(probes), recorded_estimate,
                          redetected_estimate, tuple(notes),
                          map_summary(record.maps[-1]) if record.maps else None)


def _fmt_point(point: Point | None) -> str:
    if point is None:
        return "-"
    return (f"{point.a:.6g} [{point.a_lower:.6g}, {point.a_upper:.6g}]"
            + ("" if point.confirmed else " unconfirmed"))


def _fmt_estimate(e: EstimateSummary | None) -> str:
    if e is None:
        return "-"
    if e.failed:
        return f"FAILED: {e.reason}"
    verdict = "damage detected" if e.damage_detected else "no damage detected"
    return (f"{verdict}, level {e.best_level:.4f} +- {e.best_level_std:.4f} at x = "
            f"{e.best_location:.4f} +- {e.best_location_std:.4f}"
            + (" (low confidence)" if e.low_confidence else ""))


def format_analysis(result: AnalysisResult) -> str:
    """Recorded and re-detected results side by side."""
    lines = [f"{'b':>10}  {'recorded a [interval]':<36}{'re-detected a [interval]':<36}agree"]
    for p in result.points:
        lines.append(f"{p.b:>10.4g}  {_fmt_point(p.recorded):<36}{_fmt_point(p.redetected):<36}"
                     f"{'yes' if p.agree else 'NO'}")
    lines.append(f"probes re-measured: {len(result.probes)}")
    lines += [f"  b={p.b:<8.4g} a={p.a:<12.6g} growth rate {p.growth_rate:+.5f} +- "
              f"{p.error:.1e}, frequency {p.frequency:.3f} ({p.samples} samples)"
              for p in result.probes]
    lines.append(f"estimate recorded:    {_fmt_estimate(result.recorded_estimate)}")
    lines.append(f"estimate re-detected: {_fmt_estimate(result.redetected_estimate)}")
    agreement = result.estimate_agreement
    lines.append("estimates agree: " + ("n/a" if agreement is None else "yes" if agreement.agree
                                        else f"NO (within {AGREEMENT_K:g} combined sigmas)"))
    lines += [f"  differs: {difference}" for difference in
              (agreement.differences if agreement else ())]
    if result.recorded_map is not None:
        recorded_map = result.recorded_map
        lines.append("damage map recorded:  " + (
            f"FAILED: {recorded_map['reason']}" if recorded_map["failed"] else
            f"{recorded_map['summary']} ({recorded_map['points_used']} points)"))
    lines += [f"note: {note}" for note in result.notes]
    lines.append("consistent" if result.consistent else "INCONSISTENT: the recorded results "
                 "and the re-analysis disagree beyond their intervals")
    return "\n".join(lines)
