"""Offline re-analysis of a recorded interrogation, without a ROS graph.

From the bag's messages (found by type, so any namespace works):

1. the recorded ``BoundaryPoint`` and ``DamageEstimate`` messages (what the
   live scheduler and detector published);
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
intervals, and the estimates within their standard deviations.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from ..core.validation import BifmorphError, ConvergenceError, ParameterError
from .reader import Bag

SENSOR_TYPE = "bifmorph_msgs/msg/SensorSample"
GAINS_TYPE = "bifmorph_msgs/msg/FeedbackGains"
BOUNDARY_TYPE = "bifmorph_msgs/msg/BoundaryPoint"
ESTIMATE_TYPE = "bifmorph_msgs/msg/DamageEstimate"
COMMAND_TYPE = "bifmorph_msgs/msg/ActuatorCommand"

#: Two-sided 95 % normal quantile: estimates agree within this many combined sigmas.
AGREEMENT_Z = 1.96
#: An estimate whose set of consistent locations is larger has not resolved the location.
RESOLVED_LOCATIONS = 3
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
    """A boundary point: ``a`` at ``b`` with its interval ``[a_lower, a_upper]``."""

    b: float
    a: float
    a_lower: float
    a_upper: float
    frequency: float = math.nan
    probes: int = 0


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
    """The fields of a damage estimate that are compared."""

    method: str
    damage_detected: bool
    best_location: float
    best_location_std: float
    best_level: float
    best_level_std: float
    identifiable_set: tuple = ()
    points_used: int = 0
    summary: str = ""


def estimates_agree(a: EstimateSummary, b: EstimateSummary) -> bool:
    """Same verdict; when damage is found, level within :data:`AGREEMENT_Z` combined
    sigmas and each best location inside the other's identifiable set (or within
    the combined location sigmas)."""
    if a.damage_detected != b.damage_detected:
        return False
    if not a.damage_detected:
        return True

    def inside(x, values):
        return any(abs(x - v) < 1e-9 for v in values)

    if max(len(a.identifiable_set), len(b.identifiable_set)) > RESOLVED_LOCATIONS:
        # the location is not resolved (e.g. one b value): the best level then only
        # says which candidate won, so agreeing means sharing consistent locations
        return any(inside(x, b.identifiable_set) for x in a.identifiable_set)
    level_ok = abs(a.best_level - b.best_level) <= AGREEMENT_Z * math.hypot(
        a.best_level_std, b.best_level_std)

    location_ok = (inside(a.best_location, b.identifiable_set)
                   or inside(b.best_location, a.identifiable_set)
                   or abs(a.best_location - b.best_location) <= AGREEMENT_Z * math.hypot(
                       a.best_location_std, b.best_location_std))
    return level_ok and location_ok


@dataclass(frozen=True)
class AnalysisResult:
    """Recorded vs re-detected points and estimates; ``consistent`` is the verdict."""

    points: tuple
    probes: tuple
    recorded_estimate: EstimateSummary | None
    redetected_estimate: EstimateSummary | None
    notes: tuple = field(default_factory=tuple)

    @property
    def points_agree(self) -> bool:
        return all(p.agree for p in self.points)

    @property
    def estimates_agree(self) -> bool | None:
        if self.recorded_estimate is None or self.redetected_estimate is None:
            return None
        return estimates_agree(self.recorded_estimate, self.redetected_estimate)

    @property
    def consistent(self) -> bool:
        return self.points_agree and self.estimates_agree is not False

    def as_dict(self) -> dict:
        return {"consistent": self.consistent, "points_agree": self.points_agree,
                "estimates_agree": self.estimates_agree,
                "points": [{**asdict(p), "agree": p.agree} for p in self.points],
                "probes": [asdict(p) for p in self.probes],
                "recorded_estimate": (asdict(self.recorded_estimate)
                                      if self.recorded_estimate else None),
                "redetected_estimate": (asdict(self.redetected_estimate)
                                        if self.redetected_estimate else None),
                "notes": list(self.notes)}


# -- reading ---------------------------------------------------------------------------

@dataclass
class _Record:
    samples: list = field(default_factory=list)   # (step, sim_time, w, w', log_time)
    gains: list = field(default_factory=list)     # (log_time, message)
    answers: dict = field(default_factory=dict)   # step -> gains_sequence of its command
    points: dict = field(default_factory=dict)    # (scenario, b, index) -> message
    estimates: list = field(default_factory=list)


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
    return record


# -- re-detection ----------------------------------------------------------------------

def measure_probes(samples: list, gains: list, *, settle: float, dwell: float = math.inf,
                   mode_band=(0.0, math.inf), answers: dict | None = None) -> list[Probe]:
    """Growth rate of every kicked dwell (see the module notes).

    ``answers`` maps a step to the ``gains_sequence`` its recorded command
    carries: a dwell then starts at the first sample answered with its gains,
    not at ``apply_from_step`` (a controller on loaded cores took gains up to
    ~1000 samples late, and a window from ``apply_from_step`` mixed two gains).
    """
    from ..core.onset import estimate_modes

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

def _summary_of(estimate) -> EstimateSummary:
    method = getattr(estimate, "method", "")
    if isinstance(method, int):
        method = ("model-based", "model-less")[method] if method in (0, 1) else str(method)
    return EstimateSummary(
        method=method, damage_detected=bool(estimate.damage_detected),
        best_location=float(estimate.best_location),
        best_location_std=float(estimate.best_location_std),
        best_level=float(estimate.best_level), best_level_std=float(estimate.best_level_std),
        identifiable_set=tuple(float(x) for x in estimate.identifiable_set),
        points_used=int(estimate.points_used), summary=str(estimate.summary))


def reidentify(points: list[Point], recorded_points: list) -> EstimateSummary:
    """Model-based identification of the re-detected points, with the recorded loop."""
    from ..core.identification import BoundaryObservation, identify_panel_damage
    from ..core.panel import PanelParameters
    from ..core.stability import SampledLoop

    reference = recorded_points[0]
    params = PanelParameters(sensor_location=reference.sensor_location,
                             actuator_location=reference.actuator_location)
    loop = SampledLoop(period=reference.control_period)
    observations = [BoundaryObservation.from_interval(p.a, p.b, p.a_lower, p.a_upper)
                    for p in points if p.a_upper > p.a_lower]
    return _summary_of(identify_panel_damage(observations, params, loop))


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
    from ..core.sweep import SweepConfig

    defaults = SweepConfig()
    settle = defaults.settle if settle is None else settle
    record = _read(bag)
    notes = []
    probes = measure_probes(record.samples, record.gains, settle=settle,
                            dwell=defaults.dwell, mode_band=defaults.mode_band,
                            answers=record.answers)
    redetected = redetect(probes)
    recorded_msgs = sorted(record.points.values(), key=lambda m: (m.b, m.index))
    recorded = [Point(m.b, m.a, m.a_lower, m.a_upper, m.frequency) for m in recorded_msgs]
    comparisons = []
    remaining = list(redetected)
    for point in recorded:
        match = next((p for p in remaining if abs(p.b - point.b) <= B_MATCH), None)
        if match is not None:
            remaining.remove(match)
        comparisons.append(PointComparison(point.b, point, match))
    comparisons += [PointComparison(p.b, None, p) for p in remaining]
    if not record.samples:
        notes.append("no SensorSample messages: nothing to re-detect")
    if not recorded:
        notes.append("no BoundaryPoint messages recorded")
    recorded_estimate = _summary_of(record.estimates[-1]) if record.estimates else None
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
                          redetected_estimate, tuple(notes))


def _fmt_point(point: Point | None) -> str:
    if point is None:
        return "-"
    return f"{point.a:.6g} [{point.a_lower:.6g}, {point.a_upper:.6g}]"


def _fmt_estimate(e: EstimateSummary | None) -> str:
    if e is None:
        return "-"
    if not e.damage_detected:
        return "no damage detected"
    return (f"level {e.best_level:.4f} +- {e.best_level_std:.4f} at x = "
            f"{e.best_location:.4f} +- {e.best_location_std:.4f}")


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
    agree = result.estimates_agree
    lines.append("estimates agree: " + ("n/a" if agree is None else "yes" if agree else "NO"))
    lines += [f"note: {note}" for note in result.notes]
    lines.append("consistent" if result.consistent else "INCONSISTENT: the recorded results "
                 "and the re-analysis disagree beyond their intervals")
    return "\n".join(lines)
