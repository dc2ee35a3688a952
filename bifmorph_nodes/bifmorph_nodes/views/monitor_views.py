"""The monitor's Rerun views of a bifmorph run, fed plain values one message at a time.

ROS-free: everything here takes plain values (the monitor node converts the
messages) and logs to a :class:`rerun.RecordingStream` on the ``sim_time``
timeline (nondimensional time tau, shown as seconds: 1 s = 1 tau).

The views follow the paper's figures: the (a, b) plane with the predicted
healthy Hopf boundary, the measured points with their intervals and the
fitted damaged boundary (Figs. 13, 14); the limit cycle, w against dw/dtau at
the sensor (Figs. 11, 16); the limit-cycle amplitude along the boundary
(Fig. 15); the deflection shape; the damage estimate along the panel and the
fused multi-station damage map (:mod:`.damage_map`); time
series of w, w', force, gains, growth rate and frequencies; the events.

High-rate signals (the plant's trace, or sensor samples and actuator
commands, 2000-5000 per second) are decimated for display, buffered by
:class:`ColumnBatch` and sent as columns with ``send_columns``, one chunk
per entity per flush; everything else is logged per message and batched
into chunks by the recording (:data:`FLUSH_TICKS`), so a demo-length
recording holds a few hundred chunks and opens in a browser in seconds.
Malformed input (NaN, empty or mismatched arrays) is drawn as far
as it makes sense, counted by :class:`ProblemLog` and reported once.

Rerun's 2D views draw y downwards, keep a 1:1 aspect ratio and have no
axes, so each plot lives under an entity carrying a static ``Transform3D``
that flips y and stretches it (:class:`DisplayScales`: by default so that the
frame keeps its view's shape), with axes drawn under it (:mod:`.axes`);
hovering still shows the logged values. The damage estimate along x is a bar chart (its own axes).
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import rerun as rr

from .axes import PlotAxes
from .buffers import ColumnBatch, PhasePortrait, ProblemLog, SimClock, common_length
from .damage_map import DamageMapSnapshot, describe, log_damage_map
from .entities import (
    AB_PLANE,
    AMPLITUDE,
    BAR_FILL,
    BOUNDARY_EVENTS,
    BRACKET_LOWER,
    BRACKET_UPPER,
    CONTROLLER_EVENTS,
    DAMAGE_BEST,
    DAMAGE_LEVELS,
    DAMAGE_MAP,
    DAMAGE_UNIDENTIFIABLE,
    DAMAGED_BOUNDARY,
    DAMAGED_COLOR,
    DEFAULT_BAR_WIDTH,
    DEFLECTION,
    DETECTOR_EVENTS,
    DISPLACEMENT,
    FORCE,
    FRAME_ASPECTS,
    FREQUENCY,
    GAIN_A,
    GAIN_B,
    GROWTH_RATE,
    HEALTHY_BOUNDARY,
    HEALTHY_COLOR,
    IDENTIFIABLE_COLOR,
    MAX_FREQUENCIES,
    MEASURED_INTERVALS,
    MEASURED_POINTS,
    MONITOR_EVENTS,
    PANEL,
    PHASE_PORTRAIT,
    PLANT_EVENTS,
    PREDICTED_A,
    SCHEDULER_EVENTS,
    SLOPE,
    TIMELINE,
    UNIDENTIFIABLE_COLOR,
    DisplayScales,
    is_finite_number,
    scenario_color,
    scenario_part,
)
from .recording import log_styles

# -- configuration --------------------------------------------------------------------


# -- blueprint and recording ------------------------------------------------------------


# -- malformed input ---------------------------------------------------------------------


# -- time -------------------------------------------------------------------------------


# -- high-rate signals ----------------------------------------------------------------------


# -- records the node builds from messages ----------------------------------------------------

@dataclass(frozen=True)
class SchedulerSnapshot:
    """What the monitor shows of a scheduler status (fields as in SchedulerStatus.msg)."""

    phase: str
    strategy: str = ""
    a: float = math.nan
    b: float = math.nan
    b_index: int = 0
    b_count: int = 0
    points_found: int = 0
    growth_rate: float = math.nan
    frequencies: tuple[float, ...] = ()
    predicted_a: float = math.nan
    a_lower: float = math.nan
    a_upper: float = math.nan
    message: str = ""


@dataclass(frozen=True)
class PlantSnapshot:
    """What the monitor shows of a plant status (fields as in PlantStatus.msg)."""

    state: str
    mode: str = ""
    scenario: str = ""
    fault: str = ""
    late_commands: int = 0
    stale_commands: int = 0
    rejected_commands: int = 0
    max_abs_displacement: float = math.nan


@dataclass(frozen=True)
class MeasuredPoint:
    """A measured boundary point (fields as in BoundaryPoint.msg)."""

    kind: str
    a: float
    b: float
    a_lower: float = math.nan
    a_upper: float = math.nan
    frequency: float = math.nan
    amplitude: float = math.nan
    subcritical: bool = False
    scenario: str = ""
    index: int = 0


@dataclass(frozen=True)
class DamageSnapshot:
    """A damage estimate (fields as in DamageEstimate.msg)."""

    method: str
    scenario: str = ""
    locations: tuple[float, ...] = ()
    levels: tuple[float, ...] = ()
    level_std: tuple[float, ...] = ()
    identifiable: tuple[bool, ...] = ()
    best_location: float = math.nan
    best_location_std: float = math.nan
    best_level: float = math.nan
    best_level_std: float = math.nan
    damage_detected: bool = False
    low_confidence: bool = False
    points_used: int = 0
    summary: str = ""

    @property
    def allows_fit(self) -> bool:
        """True when the estimate names one damage a model can be built from."""
        return (self.damage_detected and not self.low_confidence
                and is_finite_number(self.best_location) and 0.0 < self.best_location < 1.0
                and is_finite_number(self.best_level) and 0.0 < self.best_level < 1.0)


# -- the views -------------------------------------------------------------------------------

def _fmt(value: float, spec: str = ".5g") -> str:
    return format(value, spec) if is_finite_number(value) else "nan"


class MonitorViews:
    """All views of one recording, fed with plain values; the monitor node's back end.

    Parameters
    ----------
    recording : rerun.RecordingStream
    scales : DisplayScales
    problems : ProblemLog
    portrait_samples : int
        Samples in the phase portrait (800 = two flutter periods at h = 0.0005).
    decimation : int
        Keep every n-th sensor sample and command in the time series (>= 1;
        the limit cycle takes every sample).
    """

    def __init__(self, recording: rr.RecordingStream, *, scales: DisplayScales = DisplayScales(),
                 problems: ProblemLog, portrait_samples: int = 800, decimation: int = 1):
        self.recording = recording
        self.problems = problems
        self.clock = SimClock()
        self.decimation = max(1, int(decimation))
        self.sensor = ColumnBatch((DISPLACEMENT, SLOPE))
        self.command = ColumnBatch((FORCE,))
        self.portrait = PhasePortrait(portrait_samples)
        self.scenario = ""
        self._sample_count = 0
        self._command_count = 0
        self._measured: dict[str, list[MeasuredPoint]] = {}
        self._last_scheduler: tuple | None = None
        self._last_plant: tuple | None = None
        self._last_gains: tuple | None = None
        titles = {AB_PLANE: ("a", "b"), PHASE_PORTRAIT: ("w", "dw/dtau"),
                  AMPLITUDE: ("b", "amplitude"), PANEL: ("x", "w"),
                  DAMAGE_MAP: ("x", "damage level")}
        self.axes = {root: PlotAxes(root, *names, stretch=scales.of(root),
                                    aspect=FRAME_ASPECTS[root])
                     for root, names in titles.items()}
        self.axes[PANEL].include([(0.0, 0.0), (1.0, 0.0)])  # the panel spans x in [0, 1]
        log_styles(recording)

    # - helpers -
    def _at(self, t: float) -> None:
        self.recording.set_time(TIMELINE, duration=t)

    def _cover(self, root: str, points) -> None:
        """Grow the axes of plot ``root`` over ``points`` (redrawn when the ticks change)."""
        self.axes[root].include(points)
        self.axes[root].draw(self.recording)

    def event(self, path: str, text: str, level: str = rr.TextLogLevel.INFO, *,
              t: float | None = None) -> None:
        """A line in the events view at time ``t`` (default: the latest sim time)."""
        self._at(self.clock.latest if t is None else t)
        self.recording.log(path, rr.TextLog(text, level=level))

    # - high rate -
    def sensor_sample(self, step: int, sim_time: float, displacement: float, slope: float,
                      period: float) -> None:
        """One SensorSample: O(1), buffered until :meth:`flush_signals`."""
        if not all(map(is_finite_number, (displacement, slope, sim_time))):
            self.problems.note("sensor/sample", "non-finite values",
                               f"step {step}: w={displacement}, w'={slope}, t={sim_time}")
        t = self.clock.observe_sample(step, sim_time, period)
        self.portrait.append(step, t, displacement)
        self._sample_count += 1
        if self._sample_count % self.decimation == 0:
            self.sensor.append(t, displacement, slope)

    def actuator_command(self, step: int, force: float, stamp: float) -> None:
        """One ActuatorCommand: O(1), placed at the sample it answers."""
        if not is_finite_number(force):
            self.problems.note("actuator/command", "non-finite force", f"step {step}: {force}")
        self._command_count += 1
        if self._command_count % self.decimation == 0:
            self.command.append(self.clock.at_step(step, stamp), force)

    def trace(self, first_step: int, first_time: float, period: float,
              displacement: Sequence[float], slope: Sequence[float],
              force: Sequence[float]) -> None:
        """A SensorTrace: consecutive samples with their forces, buffered like single ones."""
        n = common_length("plant/trace", self.problems, displacement=displacement, slope=slope,
                          force=force)
        w, dw, f = (np.asarray(values[:n], dtype=float)
                    for values in (displacement, slope, force))
        if not (np.isfinite(w).all() and np.isfinite(dw).all() and np.isfinite(f).all()):
            self.problems.note("plant/trace", "non-finite values",
                               f"in the {n} samples from step {first_step}")
        if n == 0 or not (is_finite_number(period) and period > 0.0):
            self.problems.note("plant/trace", "empty trace or no control period",
                               f"{n} samples, period {period}")
            return
        steps = first_step + np.arange(n)
        times = self.clock.observe_sample(first_step, first_time, period) + np.arange(n) * period
        self.clock.observe_sample(int(steps[-1]), float(times[-1]), period)
        self.portrait.extend(steps, times, w)
        # the same rows single samples would keep: every decimation-th one counted
        keep = (self._sample_count + 1 + np.arange(n)) % self.decimation == 0
        self._sample_count += n
        self._command_count += n
        self.sensor.extend(times[keep], w[keep], dw[keep])
        self.command.extend(times[keep], f[keep])

    def flush_signals(self) -> int:
        """Send the buffered samples and commands; returns the number of rows sent."""
        return self.sensor.flush(self.recording) + self.command.flush(self.recording)

    def log_portrait(self) -> None:
        """Draw the recent limit cycle (called at a low wall rate: it is the whole window)."""
        points = self.portrait.points()
        if len(points) < 2:
            return
        self._at(self.clock.latest)
        self._cover(PHASE_PORTRAIT, points)
        self.recording.log(f"{PHASE_PORTRAIT}/{scenario_part(self.scenario)}",
                           rr.LineStrips2D([points], colors=[scenario_color(self.scenario)],
                                           labels=[self.scenario or "unnamed"]))

    # - low rate -
    def gains(self, t: float, *, a: float, b: float, enabled: bool, kick_force: float,
              kick_samples: int, sequence: int) -> None:
        """FeedbackGains: a, b as step series; enable/kick changes as events."""
        self._at(t)
        for path, value in ((GAIN_A, a), (GAIN_B, b)):
            if is_finite_number(value):
                self.recording.log(path, rr.Scalars(value))
            else:
                self.problems.note("controller/gains", "non-finite gain", f"{path}={value}")
        state = (enabled, kick_force if kick_samples else 0.0)
        if state != self._last_gains:
            self._last_gains = state
            text = f"gains #{sequence}: a={_fmt(a)} b={_fmt(b)} " + (
                "enabled" if enabled else "FEEDBACK CUT")
            if kick_samples:
                text += f", kick {_fmt(kick_force)} for {kick_samples} samples"
            self.event(CONTROLLER_EVENTS, text,
                       rr.TextLogLevel.INFO if enabled else rr.TextLogLevel.WARN, t=t)

    def scheduler_status(self, t: float, status: SchedulerSnapshot) -> None:
        """Growth rate, frequencies, bracket and prediction; phase/message changes as events."""
        self._at(t)
        for path, value in ((GROWTH_RATE, status.growth_rate), (PREDICTED_A, status.predicted_a),
                            (BRACKET_LOWER, status.a_lower), (BRACKET_UPPER, status.a_upper)):
            if is_finite_number(value):  # NaN means "none" in SchedulerStatus.msg
                self.recording.log(path, rr.Scalars(value))
        for index, value in enumerate(status.frequencies[:MAX_FREQUENCIES]):
            if is_finite_number(value):
                self.recording.log(f"{FREQUENCY}/{index}", rr.Scalars(value))
        key = (status.phase, status.b_index, status.message)
        if key != self._last_scheduler:
            self._last_scheduler = key
            level = (rr.TextLogLevel.WARN if status.phase in ("aborted", "recovering")
                     else rr.TextLogLevel.INFO)
            self.event(SCHEDULER_EVENTS,
                       f"[{status.phase}] {status.strategy} b={_fmt(status.b)} "
                       f"({status.b_index + 1}/{status.b_count}) a={_fmt(status.a)} "
                       f"bracket=[{_fmt(status.a_lower)}, {_fmt(status.a_upper)}] "
                       f"points={status.points_found}: {status.message}", level, t=t)

    def plant_status(self, t: float, status: PlantSnapshot) -> None:
        """State, fault and scenario changes as events; the scenario names later views."""
        if status.scenario != self.scenario:
            self.portrait.clear()
            self.scenario = status.scenario
        key = (status.state, status.mode, status.scenario, status.fault)
        if key == self._last_plant:
            return
        self._last_plant = key
        text = f"plant {status.state} ({status.mode}), scenario {status.scenario or 'unnamed'}"
        level = rr.TextLogLevel.INFO
        if status.fault:
            text += f": FAULT {status.fault}"
            level = rr.TextLogLevel.ERROR
        text += (f"; commands late {status.late_commands}, stale {status.stale_commands}, "
                 f"rejected {status.rejected_commands}; max |w| "
                 f"{_fmt(status.max_abs_displacement, '.3g')}")
        self.event(PLANT_EVENTS, text, level, t=t)

    def deflection(self, t: float, x: Sequence[float], w: Sequence[float]) -> None:
        """DeflectionShape as one line strip; non-finite nodes break it into pieces."""
        n = common_length("plant/shape", self.problems, x=x, w=w)
        if n == 0:
            self.problems.note("plant/shape", "empty shape")
            return
        points = np.column_stack((np.asarray(x[:n], dtype=float),
                                  np.asarray(w[:n], dtype=float)))
        good = np.isfinite(points).all(axis=1)
        if not good.all():
            self.problems.note("plant/shape", "non-finite values")
        pieces = (piece[np.isfinite(piece).all(axis=1)]
                  for piece in np.split(points, np.flatnonzero(~good)))
        strips = [piece for piece in pieces if len(piece) >= 2]
        self._at(t)
        for strip in strips:
            self._cover(PANEL, strip)
        self.recording.log(DEFLECTION, rr.LineStrips2D(strips, colors=[scenario_color(
            self.scenario)]))

    def boundary_point(self, t: float, point: MeasuredPoint) -> None:
        """A measured point: redraws that scenario's points, intervals and amplitudes."""
        if not (is_finite_number(point.a) and is_finite_number(point.b)):
            self.problems.note("boundary/points", "non-finite a or b",
                               f"a={point.a}, b={point.b}")
            return
        points = self._measured.setdefault(point.scenario, [])
        points.append(point)
        part = scenario_part(point.scenario)
        color = scenario_color(point.scenario)
        label = point.scenario or "unnamed"
        self._at(t)
        self._cover(AB_PLANE, [(p.a, p.b) for p in points] + [
            (a, p.b) for p in points for a in (p.a_lower, p.a_upper)])
        self.recording.log(f"{MEASURED_POINTS}/{part}", rr.Points2D(
            [(p.a, p.b) for p in points], colors=[color], radii=[-4.0], labels=[label]))
        bars = [[(p.a_lower, p.b), (p.a_upper, p.b)] for p in points
                if is_finite_number(p.a_lower) and is_finite_number(p.a_upper)]
        if bars:
            self.recording.log(f"{MEASURED_INTERVALS}/{part}",
                               rr.LineStrips2D(bars, colors=[color], radii=[-1.5]))
        amplitudes = sorted((p.b, p.amplitude) for p in points if is_finite_number(p.amplitude))
        if amplitudes:
            self._cover(AMPLITUDE, amplitudes)
            self.recording.log(f"{AMPLITUDE}/{part}", rr.Points2D(
                amplitudes, colors=[color], radii=[-4.0], labels=[label]))
        self.event(BOUNDARY_EVENTS,
                   f"{point.kind} point #{point.index} ({label}): a={_fmt(point.a)} in "
                   f"[{_fmt(point.a_lower)}, {_fmt(point.a_upper)}] at b={_fmt(point.b)}, "
                   f"frequency {_fmt(point.frequency, '.4g')}, amplitude "
                   f"{_fmt(point.amplitude, '.3g')}"
                   f"{', subcritical' if point.subcritical else ''}", t=t)

    def damage_estimate(self, t: float, estimate: DamageSnapshot) -> None:
        """Levels as bars along x (identifiable: blue, not: grey), the best one red.

        A bar chart, because Rerun's plot views have axes and ticks and its 2D
        views do not; the standard deviations are in the detector's event line.
        """
        n = common_length("detector/estimate", self.problems, locations=estimate.locations,
                          levels=estimate.levels)
        identifiable = list(estimate.identifiable[:n])
        if len(identifiable) < n:
            self.problems.note("detector/estimate", "short identifiable",
                               f"{len(estimate.identifiable)} for {n} locations")
            identifiable += [False] * (n - len(identifiable))
        rows = sorted((x, level, flag) for x, level, flag in
                      zip(estimate.locations[:n], estimate.levels[:n], identifiable, strict=True)
                      if is_finite_number(x) and is_finite_number(level))
        if len(rows) < n:
            self.problems.note("detector/estimate", "non-finite location or level")
        self._at(t)
        x = np.array([row[0] for row in rows])
        spacing = np.diff(x)
        width = (BAR_FILL * spacing[spacing > 0].min() if (spacing > 0).any()
                 else DEFAULT_BAR_WIDTH)
        if rows:
            for path, color, wanted in ((DAMAGE_LEVELS, IDENTIFIABLE_COLOR, True),
                                        (DAMAGE_UNIDENTIFIABLE, UNIDENTIFIABLE_COLOR, False)):
                # both charts share the abscissa: a bar of the other kind is drawn as zero
                self.recording.log(path, rr.BarChart(
                    [level if flag == wanted else 0.0 for _, level, flag in rows],
                    abscissa=x, widths=np.full(len(rows), width), color=color))
        elif n == 0 and not estimate.summary:
            self.problems.note("detector/estimate", "no locations")
        if is_finite_number(estimate.best_location) and is_finite_number(estimate.best_level):
            self.recording.log(DAMAGE_BEST, rr.BarChart(
                [estimate.best_level], abscissa=[estimate.best_location],
                widths=[0.5 * width], color=DAMAGED_COLOR))
        level = rr.TextLogLevel.WARN if estimate.damage_detected else rr.TextLogLevel.INFO
        self.event(DETECTOR_EVENTS,
                   f"{estimate.method} estimate ({estimate.scenario or 'unnamed'}, "
                   f"{estimate.points_used} points"
                   f"{', LOW CONFIDENCE' if estimate.low_confidence else ''}): "
                   f"{estimate.summary}; best {_fmt(estimate.best_level, '.3g')} +- "
                   f"{_fmt(estimate.best_level_std, '.2g')} at x = "
                   f"{_fmt(estimate.best_location, '.3g')} +- "
                   f"{_fmt(estimate.best_location_std, '.2g')}", level, t=t)

    def damage_map(self, t: float, snapshot: DamageMapSnapshot) -> None:
        """The detector's map along the panel at time ``t`` (:mod:`.damage_map`), one event."""
        self._at(t)
        log_damage_map(self.recording, snapshot, axes=self.axes[DAMAGE_MAP],
                       problems=self.problems)
        level = rr.TextLogLevel.WARN if snapshot.damages else rr.TextLogLevel.INFO
        self.event(DETECTOR_EVENTS, describe(snapshot), level, t=t)

    def predicted_boundary(self, points: Sequence[tuple[float, float]], description: str
                           ) -> None:
        """The healthy boundary from the core: static, drawn for the whole run."""
        good = [(a, b) for a, b in points if is_finite_number(a) and is_finite_number(b)]
        if len(good) < 2:
            self.problems.note("monitor", "predicted boundary has fewer than two points")
            return
        self._cover(AB_PLANE, good)
        self.recording.log(HEALTHY_BOUNDARY, rr.LineStrips2D(
            [good], colors=[HEALTHY_COLOR], radii=[-2.0], labels=["healthy (predicted)"]),
            static=True)
        self.recording.log(MONITOR_EVENTS, rr.TextLog(
            f"predicted healthy boundary: {description}"), static=True)

    def damaged_fit(self, t: float, points: Sequence[tuple[float, float]], label: str) -> None:
        """The boundary of the panel with the estimated damage, from the time of the estimate."""
        good = [(a, b) for a, b in points if is_finite_number(a) and is_finite_number(b)]
        if len(good) < 2:
            return
        self._at(t)
        self._cover(AB_PLANE, good)
        self.recording.log(DAMAGED_BOUNDARY, rr.LineStrips2D(
            [good], colors=[DAMAGED_COLOR], radii=[-2.0], labels=[label]))


# -- boundary predictions in a background process -----------------------------------------------


