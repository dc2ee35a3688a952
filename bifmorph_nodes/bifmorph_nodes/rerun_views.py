"""Rerun views of a bifmorph run: entity paths, default blueprint, sinks, batching.

ROS-free: everything here takes plain values (the monitor node converts the
messages) and logs to a :class:`rerun.RecordingStream` on the ``sim_time``
timeline (nondimensional time tau, shown as seconds: 1 s = 1 tau).

The views follow the paper's figures: the (a, b) plane with the predicted
healthy Hopf boundary, the measured points with their intervals and the
fitted damaged boundary (Figs. 13, 14); the limit cycle, w against dw/dtau at
the sensor (Figs. 11, 16); the limit-cycle amplitude along the boundary
(Fig. 15); the deflection shape; the damage estimate along the panel; time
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
that flips y and stretches it by a display scale (:class:`DisplayScales`),
with axes drawn under it (:mod:`.rerun_axes`); hovering still shows the
logged values. The damage estimate along x is a bar chart (its own axes).
"""
from __future__ import annotations

import math
import multiprocessing
import os
import signal
import zlib
from collections import Counter, deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from .core.validation import ParameterError, require_choice, require_positive
from .rerun_axes import PlotAxes

#: Application id of every bifmorph recording (processes that share it and a
#: ``recording_id`` merge into one recording).
APPLICATION_ID = "bifmorph"
#: The timeline everything is logged on: simulated time tau.
TIMELINE = "sim_time"

# -- entity paths -------------------------------------------------------------------
DISPLACEMENT = "signals/displacement"
SLOPE = "signals/slope"
FORCE = "signals/force"
GAIN_A = "gains/a"
GAIN_B = "gains/b"
PREDICTED_A = "gains/predicted_a"
BRACKET_LOWER = "gains/bracket_lower"
BRACKET_UPPER = "gains/bracket_upper"
GROWTH_RATE = "scheduler/growth_rate"
FREQUENCY = "scheduler/frequency"  # children 0, 1, ... (first MAX_FREQUENCIES)
AB_PLANE = "ab_plane"
HEALTHY_BOUNDARY = "ab_plane/healthy_predicted"
MEASURED_POINTS = "ab_plane/measured"  # children: one per scenario
MEASURED_INTERVALS = "ab_plane/intervals"  # children: one per scenario
DAMAGED_BOUNDARY = "ab_plane/damaged_fit"
AMPLITUDE = "amplitude"  # children: one per scenario (Fig. 15)
PHASE_PORTRAIT = "phase_portrait"  # children: one per scenario (Figs. 11, 16)
PANEL = "panel"
DEFLECTION = "panel/deflection"
DAMAGE = "damage"
DAMAGE_LEVELS = "damage/levels"  # bar chart: identifiable locations
DAMAGE_UNIDENTIFIABLE = "damage/unidentifiable"  # bar chart: the others
DAMAGE_BEST = "damage/best"  # bar chart: one bar at the best estimate
EVENTS = "events"
SCHEDULER_EVENTS = "events/scheduler"
PLANT_EVENTS = "events/plant"
CONTROLLER_EVENTS = "events/controller"
BOUNDARY_EVENTS = "events/boundary"
DETECTOR_EVENTS = "events/detector"
MONITOR_EVENTS = "events/monitor"

#: Damage bars: the fraction of the spacing of the locations a bar fills, and
#: the width of a lone bar (one section at m = 80 is 0.0125 wide).
BAR_FILL = 0.8
DEFAULT_BAR_WIDTH = 0.0125
#: Modal frequencies of the scheduler status plotted (the two that coalesce at flutter).
MAX_FREQUENCIES = 3
#: Stamps at or above this many seconds are wall-clock (Unix epoch; 1e8 s is
#: 1973), never sim time: such messages take the latest sim time seen.
WALL_CLOCK_STAMP = 1e8

#: Colours: healthy prediction, measurement palette (per scenario), fit, flags.
HEALTHY_COLOR = (120, 200, 120)
DAMAGED_COLOR = (230, 90, 60)
IDENTIFIABLE_COLOR = (60, 140, 230)
UNIDENTIFIABLE_COLOR = (150, 150, 150)
PALETTE = ((31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
           (140, 86, 75), (227, 119, 194), (188, 189, 34), (23, 190, 207))

SINKS = ("spawn", "connect", "serve", "save")
#: Wall seconds the recording collects logged rows before cutting them into
#: chunks (Rerun's default 0.2 s made 3,310 chunks of a 56 s demo, which took
#: > 150 s to stream into a browser): a file needs no latency; a live viewer 1 s.
FLUSH_TICKS = {"save": 10.0, "spawn": 1.0, "connect": 1.0, "serve": 1.0}
#: Bytes at which the recording cuts a chunk before its tick (Rerun's default: 2 MiB).
FLUSH_BYTES = 8 * 1024 * 1024


def scenario_color(scenario: str) -> tuple[int, int, int]:
    """A stable palette colour for a scenario name (same name, same colour in every run)."""
    return PALETTE[zlib.crc32(scenario.encode()) % len(PALETTE)]


def scenario_part(scenario: str) -> str:
    """The entity-path part for a scenario (escaped; ``unnamed`` when empty)."""
    return rr.escape_entity_path_part(scenario or "unnamed")


def _finite(value) -> bool:
    try:
        return math.isfinite(value)
    except TypeError:
        return False


# -- configuration --------------------------------------------------------------------

#: Flutter frequency at the healthy Hopf point, b = 0 (rad/tau; NOTES.md: 31.7):
#: dividing dw/dtau by it makes the limit cycle of Figs. 11 and 16 a circle.
FLUTTER_FREQUENCY = 31.7


@dataclass(frozen=True)
class DisplayScales:
    """Stretch of the y axis of each 2D plot (display only; logged values are unscaled).

    Parameters
    ----------
    b : float
        (a, b) plane: b is drawn this many times taller than a (10: for b in
        [-10, 10] the sampled healthy boundary runs over a in about
        [-600, -380], measured with ``core.boundary`` at h = 0.0005).
    velocity : float
        Phase portrait: dw/dtau is drawn times this (default ``1 / FLUTTER_FREQUENCY``).
    deflection : float
        Panel shape: w is drawn times this against x in [0, 1] (4: the
        subcritical jump amplitude ~0.12 of NOTES.md spans about half the length).
    amplitude : float
        Amplitude along the boundary (Fig. 15): amplitude is drawn times this against b.
    """

    b: float = 10.0
    velocity: float = 1.0 / FLUTTER_FREQUENCY
    deflection: float = 4.0
    amplitude: float = 100.0

    def __post_init__(self):
        for name in ("b", "velocity", "deflection", "amplitude"):
            require_positive(f"{name} display scale", getattr(self, name))


@dataclass(frozen=True)
class SinkConfig:
    """Where the recording goes.

    Parameters
    ----------
    kind : {'spawn', 'connect', 'serve', 'save'}
        ``spawn`` a native viewer; ``connect`` to a running viewer at ``url``;
        ``serve`` a gRPC server plus the web viewer (headless machines: open
        ``http://HOST:web_port``); ``save`` an ``.rrd`` file at ``path``.
    path : str
        ``.rrd`` file for ``save`` (parent directories are created).
    url : str
        Viewer URL for ``connect`` (empty: ``rerun+http://127.0.0.1:9876/proxy``).
    grpc_port, web_port : int
        Ports for ``serve`` (and ``grpc_port`` is the viewer port for ``spawn``).
    """

    kind: str = "save"
    path: str = "out/bifmorph.rrd"
    url: str = ""
    grpc_port: int = 9876
    web_port: int = 9090

    def __post_init__(self):
        require_choice("sink", self.kind, SINKS)
        if self.kind == "save" and not self.path:
            raise ParameterError("path must name an .rrd file when sink is 'save', got ''")
        for name in ("grpc_port", "web_port"):
            port = getattr(self, name)
            if not 0 < port < 65536:
                raise ParameterError(f"{name} must lie in [1, 65535], got {port}")


# -- blueprint and recording ------------------------------------------------------------

def blueprint() -> rrb.Blueprint:
    """The default layout: time series left, (a, b) plane and limit cycle centre,
    panel, damage and events right."""
    def plot(name: str, root: str) -> rrb.Spatial2DView:
        # origin "/" so that the y-flipping transform on ``root`` applies.
        return rrb.Spatial2DView(name=name, origin="/", contents=f"/{root}/**")

    def series(name: str, *paths: str) -> rrb.TimeSeriesView:
        # the legend covered the curves: the name says which colour is which
        return rrb.TimeSeriesView(name=name, origin="/", contents=[f"/{p}" for p in paths],
                                  plot_legend=rrb.PlotLegend(visible=False))

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                series("w (blue), w' (orange) at the sensor vs tau", DISPLACEMENT, SLOPE),
                series("force f vs tau", FORCE),
                rrb.Tabs(series("gain a (blue), predicted (green), bracket stable (grey) / "
                                "unstable (red)", GAIN_A, PREDICTED_A, BRACKET_LOWER,
                                BRACKET_UPPER),
                         series("gain b vs tau", GAIN_B)),
                rrb.Tabs(series("growth rate sigma (1/tau)", GROWTH_RATE),
                         series("modal frequencies (rad/tau): 1 blue, 2 orange, 3 green",
                                f"{FREQUENCY}/**")),
            ),
            rrb.Vertical(
                plot("(a, b) plane: Hopf boundary (predicted green, fit red)", AB_PLANE),
                rrb.Horizontal(
                    plot("limit cycle: dw/dtau vs w", PHASE_PORTRAIT),
                    plot("amplitude along the boundary vs b", AMPLITUDE),
                ),
                row_shares=[3, 2],
            ),
            rrb.Vertical(
                plot("panel deflection w(x)", PANEL),
                rrb.BarChartView(name="damage estimate 1 - S_r along x (blue: identifiable, "
                                 "red: best)", origin=f"/{DAMAGE}",
                                 plot_legend=rrb.PlotLegend(visible=False)),
                rrb.TextLogView(name="events", origin=f"/{EVENTS}"),
            ),
            column_shares=[2, 3, 2],
        ),
        collapse_panels=False,
    )


def open_recording(sink: SinkConfig, *, recording_id: str = "",
                   application_id: str = APPLICATION_ID) -> tuple[rr.RecordingStream, str]:
    """Create the recording with its sink and the default blueprint.

    Parameters
    ----------
    sink : SinkConfig
    recording_id : str
        Processes that log with the same id merge into one recording; empty: a
        fresh random id.

    Returns
    -------
    (RecordingStream, str)
        The stream and a one-line description of where the data goes.
    """
    batching = rr.ChunkBatcherConfig(flush_tick=FLUSH_TICKS[sink.kind],
                                     flush_num_bytes=FLUSH_BYTES)
    recording = rr.RecordingStream(application_id, recording_id=recording_id or None,
                                   batcher_config=batching)
    layout = blueprint()
    if sink.kind == "save":
        Path(sink.path).parent.mkdir(parents=True, exist_ok=True)
        recording.save(sink.path, default_blueprint=layout)
        where = f"saving to {sink.path}"
    elif sink.kind == "spawn":
        recording.spawn(port=sink.grpc_port, default_blueprint=layout)
        where = f"spawned a viewer on port {sink.grpc_port}"
    elif sink.kind == "connect":
        recording.connect_grpc(sink.url or None, default_blueprint=layout)
        where = f"connected to {sink.url or 'the default viewer'}"
    else:
        uri = recording.serve_grpc(grpc_port=sink.grpc_port, default_blueprint=layout)
        rr.serve_web_viewer(web_port=sink.web_port, open_browser=False, connect_to=uri)
        where = f"serving {uri}; web viewer on http://localhost:{sink.web_port}"
    return recording, where


def close_recording(recording: rr.RecordingStream, *, timeout: float = 2.0) -> str:
    """Flush everything logged so far and close the sinks (writes an ``.rrd``'s footer).

    Returns
    -------
    str
        Empty, or why the flush failed (e.g. no viewer to connect to); the
        sinks are closed either way.
    """
    try:
        recording.flush(timeout_sec=timeout)
        return ""
    except RuntimeError as error:
        return str(error)
    finally:
        recording.disconnect()


def log_styles(recording: rr.RecordingStream, scales: DisplayScales) -> None:
    """Static series names/styles and the y-flipping plot transforms."""
    blue, orange, green, red = PALETTE[0], PALETTE[1], PALETTE[2], PALETTE[3]
    series = {  # the colours the view names quote
        DISPLACEMENT: ("w(x_s)", blue), SLOPE: ("w'(x_s)", orange), FORCE: ("force f", blue),
        GAIN_A: ("a", blue), GAIN_B: ("b", blue),
        PREDICTED_A: ("predicted a (flutter margin)", green),
        BRACKET_LOWER: ("bracket: stable a", UNIDENTIFIABLE_COLOR),
        BRACKET_UPPER: ("bracket: unstable a", red),
        GROWTH_RATE: ("growth rate sigma (1/tau)", blue),
    }
    stepwise = {GAIN_A, GAIN_B, PREDICTED_A, BRACKET_LOWER, BRACKET_UPPER}
    for path, (name, color) in series.items():
        mode = (rr.components.InterpolationMode.StepAfter if path in stepwise
                else rr.components.InterpolationMode.Linear)
        recording.log(path, rr.SeriesLines(names=name, colors=[color], interpolation_mode=mode),
                      static=True)
    for index in range(MAX_FREQUENCIES):
        recording.log(f"{FREQUENCY}/{index}",
                      rr.SeriesLines(names=f"frequency {index + 1} (rad/tau)",
                                     colors=[PALETTE[index]]), static=True)
    for root, stretch in ((AB_PLANE, scales.b), (PHASE_PORTRAIT, scales.velocity),
                          (AMPLITUDE, scales.amplitude), (PANEL, scales.deflection)):
        recording.log(root, rr.Transform3D(scale=[1.0, -stretch, 1.0]), static=True)


# -- malformed input ---------------------------------------------------------------------

class ProblemLog:
    """Counts malformed or missing input by (source, kind) and reports each kind once.

    Parameters
    ----------
    report : callable
        ``report(text)`` for the first occurrence of each kind (e.g. a logger's warn).
    """

    def __init__(self, report: Callable[[str], None]):
        self._report = report
        self.counts: Counter[tuple[str, str]] = Counter()

    def note(self, source: str, kind: str, detail: str = "") -> bool:
        """Count one problem; report it if it is the first of its kind. True if first."""
        key = (source, kind)
        self.counts[key] += 1
        if self.counts[key] == 1:
            self._report(f"{source}: {kind}{': ' + detail if detail else ''} "
                         f"(reported once, counted from now on)")
            return True
        return False

    def summary(self) -> str:
        """One line: every kind with its count, or ``no malformed input``."""
        if not self.counts:
            return "no malformed input"
        return "; ".join(f"{source}: {kind} x{count}"
                         for (source, kind), count in sorted(self.counts.items()))


def common_length(source: str, problems: ProblemLog, **arrays) -> int:
    """Length shared by the arrays; a mismatch is noted and the shortest wins."""
    lengths = {name: len(values) for name, values in arrays.items()}
    shortest = min(lengths.values()) if lengths else 0
    if len(set(lengths.values())) > 1:
        problems.note(source, "mismatched array lengths",
                      ", ".join(f"{name}={n}" for name, n in lengths.items()))
    return shortest


# -- time -------------------------------------------------------------------------------

class SimClock:
    """Sim time for every message: its own ``sim_time``, its stamp, or the latest known.

    Samples, shapes and plant status carry sim time; the plant stamps headers
    with it too (``/clock``: 1 s = 1 tau). A stamp that is zero, non-finite or
    wall-clock (>= :data:`WALL_CLOCK_STAMP`) falls back to the latest sim time.
    Commands are placed at the sample they answer.
    """

    def __init__(self):
        self.latest = 0.0
        self._sample_step: int | None = None
        self._sample_time = 0.0
        self._period = math.nan

    def observe(self, sim_time: float) -> float:
        """A message's own sim time; returns the time to log it at."""
        if _finite(sim_time) and 0.0 <= sim_time < WALL_CLOCK_STAMP:
            self.latest = float(sim_time)
        return self.latest

    def observe_sample(self, step: int, sim_time: float, period: float) -> float:
        """A sensor sample: remembers step, time and period for :meth:`at_step`."""
        t = self.observe(sim_time)
        self._sample_step, self._sample_time = step, t
        if _finite(period) and period > 0.0:
            self._period = float(period)
        return t

    def at_step(self, step: int, stamp: float) -> float:
        """Time of sample ``step`` (commands), from the last sample and the period."""
        if self._sample_step is not None and _finite(self._period):
            return self._sample_time + (step - self._sample_step) * self._period
        return self.from_stamp(stamp)

    def from_stamp(self, stamp: float) -> float:
        """A header stamp in seconds, if it is sim time; else the latest sim time."""
        if _finite(stamp) and 0.0 < stamp < WALL_CLOCK_STAMP:
            return float(stamp)
        return self.latest


# -- high-rate signals ----------------------------------------------------------------------

class ColumnBatch:
    """Buffers scalar samples of a few entities and sends them as columns.

    ``append`` is O(1) (list appends); :meth:`flush` sends one chunk per
    entity with ``send_columns`` and empties the buffer. The monitor flushes
    after every drain of its subscriptions (every ``flush_period`` wall
    seconds, at most one subscription depth of samples).

    Parameters
    ----------
    paths : sequence of str
        Entity paths, one per value passed to :meth:`append`.
    """

    def __init__(self, paths: Sequence[str]):
        self.paths = tuple(paths)
        self._times: list[float] = []
        self._values: list[list[float]] = [[] for _ in self.paths]
        self.sent = 0

    def append(self, t: float, *values: float) -> None:
        self._times.append(t)
        for column, value in zip(self._values, values, strict=True):
            column.append(value)

    def extend(self, times: np.ndarray, *columns: np.ndarray) -> None:
        """Append many rows at once (one array per entity)."""
        self._times.extend(times.tolist())
        for column, values in zip(self._values, columns, strict=True):
            column.extend(values.tolist())

    def __len__(self) -> int:
        return len(self._times)

    def flush(self, recording: rr.RecordingStream) -> int:
        """Send the buffered samples; returns how many were sent."""
        count = len(self._times)
        if count == 0:
            return 0
        index = [rr.TimeColumn(TIMELINE, duration=np.asarray(self._times, dtype=np.float64))]
        for path, column in zip(self.paths, self._values, strict=True):
            recording.send_columns(path, indexes=index,
                                   columns=rr.Scalars.columns(scalars=np.asarray(column)))
            column.clear()
        self._times.clear()
        self.sent += count
        return count


#: Half-span of the portrait's central difference, in tau: a one-sample
#: difference amplified sensor noise by sqrt(2)/h (2800x at h = 0.0005) and
#: drew the limit cycle as a smeared band. Over +-0.004 tau the noise is 16x
#: smaller at h = 0.0005 and a cycle at the flutter frequency loses
#: 1 - sinc(31.7 * 0.004) = 0.27 % of its dw/dtau amplitude.
DIFFERENCE_HALF_SPAN = 0.004


class PhasePortrait:
    """The last ``samples`` samples at the sensor, drawn as (w, dw/dtau).

    dw/dtau is the central difference over +-``DIFFERENCE_HALF_SPAN`` tau,
    taken over runs of consecutive steps only (a gap never makes a spike).
    """

    def __init__(self, samples: int):
        self.samples: deque[tuple[int, float, float]] = deque(maxlen=samples)

    def append(self, step: int, t: float, w: float) -> None:
        if _finite(w) and _finite(t):
            self.samples.append((step, t, w))

    def extend(self, steps: np.ndarray, times: np.ndarray, w: np.ndarray) -> None:
        good = np.isfinite(w) & np.isfinite(times)
        self.samples.extend(zip(steps[good].tolist(), times[good].tolist(),
                                w[good].tolist(), strict=True))

    def points(self) -> np.ndarray:
        """``[(w, dw/dtau), ...]`` of the window (fewer rows than samples: the ends)."""
        if len(self.samples) < 3:
            return np.empty((0, 2))
        steps, times, w = (np.asarray(c) for c in zip(*self.samples, strict=True))
        period = np.median(np.diff(times)) if len(times) > 1 else 0.0
        if not period > 0.0:
            return np.empty((0, 2))
        half = max(1, round(DIFFERENCE_HALF_SPAN / period))
        pieces = []
        for run in np.split(np.arange(len(steps)), np.flatnonzero(np.diff(steps) != 1) + 1):
            if len(run) > 2 * half:
                centre = run[half:-half]
                velocity = (w[centre + half] - w[centre - half]) / (
                    times[centre + half] - times[centre - half])
                pieces.append(np.column_stack((w[centre], velocity)))
        return np.concatenate(pieces) if pieces else np.empty((0, 2))

    def clear(self) -> None:
        self.samples.clear()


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
                and _finite(self.best_location) and 0.0 < self.best_location < 1.0
                and _finite(self.best_level) and 0.0 < self.best_level < 1.0)


# -- the views -------------------------------------------------------------------------------

def _fmt(value: float, spec: str = ".5g") -> str:
    return format(value, spec) if _finite(value) else "nan"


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
        self.axes = {AB_PLANE: PlotAxes(AB_PLANE, "a", "b"),
                     PHASE_PORTRAIT: PlotAxes(PHASE_PORTRAIT, "w", "dw/dtau"),
                     AMPLITUDE: PlotAxes(AMPLITUDE, "b", "amplitude"),
                     PANEL: PlotAxes(PANEL, "x", "w")}
        self.axes[PANEL].include([(0.0, 0.0), (1.0, 0.0)])  # the panel spans x in [0, 1]
        log_styles(recording, scales)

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
        if not (_finite(displacement) and _finite(slope) and _finite(sim_time)):
            self.problems.note("sensor/sample", "non-finite values",
                               f"step {step}: w={displacement}, w'={slope}, t={sim_time}")
        t = self.clock.observe_sample(step, sim_time, period)
        self.portrait.append(step, t, displacement)
        self._sample_count += 1
        if self._sample_count % self.decimation == 0:
            self.sensor.append(t, displacement, slope)

    def actuator_command(self, step: int, force: float, stamp: float) -> None:
        """One ActuatorCommand: O(1), placed at the sample it answers."""
        if not _finite(force):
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
        if n == 0 or not (_finite(period) and period > 0.0):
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
            if _finite(value):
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
            if _finite(value):  # NaN means "none" in SchedulerStatus.msg
                self.recording.log(path, rr.Scalars(value))
        for index, value in enumerate(status.frequencies[:MAX_FREQUENCIES]):
            if _finite(value):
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
        if not (_finite(point.a) and _finite(point.b)):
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
                if _finite(p.a_lower) and _finite(p.a_upper)]
        if bars:
            self.recording.log(f"{MEASURED_INTERVALS}/{part}",
                               rr.LineStrips2D(bars, colors=[color], radii=[-1.5]))
        amplitudes = sorted((p.b, p.amplitude) for p in points if _finite(p.amplitude))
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
                      if _finite(x) and _finite(level))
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
        if _finite(estimate.best_location) and _finite(estimate.best_level):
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

    def predicted_boundary(self, points: Sequence[tuple[float, float]], description: str
                           ) -> None:
        """The healthy boundary from the core: static, drawn for the whole run."""
        good = [(a, b) for a, b in points if _finite(a) and _finite(b)]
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
        good = [(a, b) for a, b in points if _finite(a) and _finite(b)]
        if len(good) < 2:
            return
        self._at(t)
        self._cover(AB_PLANE, good)
        self.recording.log(DAMAGED_BOUNDARY, rr.LineStrips2D(
            [good], colors=[DAMAGED_COLOR], radii=[-2.0], labels=[label]))


# -- boundary predictions in a background process -----------------------------------------------

@dataclass(frozen=True)
class BoundaryRequest:
    """A Hopf boundary to compute: panel parameters, loop, b range, optional one damage.

    Parameters
    ----------
    panel : dict
        ``PanelParameters`` keyword arguments (without damage).
    control_period : float
        Sampling period h of the loop (0: the continuous loop).
    b_range : (float, float)
        Range of b to follow the boundary over.
    damage_location, damage_level : float
        One section of damage (the paper's 1.25 % at m = 80); NaN: healthy.
    label : str
        Shown with the result.
    sim_time : float
        Time to draw the result at (damaged fits follow the estimate).
    """

    panel: dict = field(default_factory=dict)
    control_period: float = 0.0005
    b_range: tuple[float, float] = (-10.0, 10.0)
    damage_location: float = math.nan
    damage_level: float = math.nan
    label: str = "healthy (predicted)"
    sim_time: float = 0.0


def compute_boundary(request: BoundaryRequest) -> list[tuple[float, float]]:
    """The Hopf boundary ``[(a, b), ...]`` for the request, from the core (slow: seconds+)."""
    from .core.boundary import continue_boundary
    from .core.panel import PanelModel, PanelParameters, section_damage
    from .core.stability import ContinuousLoop, SampledLoop

    params = PanelParameters(**request.panel)
    if _finite(request.damage_location):
        params = params.with_damage(section_damage(request.damage_location,
                                                   request.damage_level, params.sections))
    loop = (SampledLoop(request.control_period) if request.control_period > 0
            else ContinuousLoop())
    points = continue_boundary(PanelModel(params), loop, b_range=tuple(request.b_range),
                               kind="hopf")
    return [(float(p.a), float(p.b)) for p in points]


def _boundary_worker(connection, request: BoundaryRequest) -> None:
    """Child process: lowest CPU priority, deaf to Ctrl-C (the parent stops it)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    os.nice(19)
    try:
        connection.send(("ok", compute_boundary(request)))
    except Exception as error:  # noqa: BLE001 - reported to the parent, never raised there
        connection.send(("error", f"{type(error).__name__}: {error}"))
    finally:
        connection.close()


class BoundaryJobs:
    """Computes boundaries one at a time in a niced child process; latest request wins.

    The continuation takes tens of CPU seconds at m = 80 (measured: ~70 s for
    b in [-20, 20]); in a child at nice 19 it neither holds the monitor's GIL
    nor takes CPU from the closed loop. :meth:`poll` (call it from a timer)
    returns finished results without blocking.

    Parameters
    ----------
    compute : callable, optional
        Replaces the child process with a synchronous ``compute(request)``
        (tests); exceptions are returned as errors like the child's.
    """

    def __init__(self, compute: Callable[[BoundaryRequest], list] | None = None):
        self._compute = compute
        self._context = multiprocessing.get_context("spawn")
        self._running: tuple | None = None  # (process, connection, request)
        self._pending: BoundaryRequest | None = None
        self._done: list[tuple[BoundaryRequest, str, object]] = []

    def submit(self, request: BoundaryRequest) -> None:
        """Queue a request (replaces a queued one that has not started)."""
        if self._compute is not None:
            try:
                self._done.append((request, "ok", self._compute(request)))
            except Exception as error:  # noqa: BLE001 - same contract as the child
                self._done.append((request, "error", f"{type(error).__name__}: {error}"))
            return
        self._pending = request
        self._start_next()

    def _start_next(self) -> None:
        if self._running is not None or self._pending is None:
            return
        request, self._pending = self._pending, None
        receiver, sender = self._context.Pipe(duplex=False)
        process = self._context.Process(target=_boundary_worker, args=(sender, request),
                                        name="bifmorph-boundary", daemon=True)
        process.start()
        sender.close()
        self._running = (process, receiver, request)

    @property
    def busy(self) -> bool:
        return self._running is not None or self._pending is not None

    def poll(self) -> list[tuple[BoundaryRequest, str, object]]:
        """Finished ``(request, 'ok' | 'error', points | message)`` since the last poll."""
        if self._running is not None:
            process, receiver, request = self._running
            result = None
            if receiver.poll():
                try:
                    result = receiver.recv()
                except EOFError:
                    result = ("error", f"boundary process exited with code {process.exitcode}")
            elif not process.is_alive():
                result = ("error", f"boundary process exited with code {process.exitcode}")
            if result is not None:
                receiver.close()
                process.join(timeout=1.0)
                self._running = None
                self._done.append((request, *result))
                self._start_next()
        done, self._done = self._done, []
        return done

    def close(self) -> None:
        """Stop a running computation and forget queued ones."""
        self._pending = None
        if self._running is not None:
            process, receiver, _ = self._running
            process.terminate()
            process.join(timeout=2.0)
            receiver.close()
            self._running = None
