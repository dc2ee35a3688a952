"""Rerun recordings of a run: sinks, the default blueprint, opening, flushing and closing."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import rerun as rr
import rerun.blueprint as rrb

from ..core.validation import ParameterError, require_choice
from .entities import (
    AB_PLANE,
    AMPLITUDE,
    APPLICATION_ID,
    BRACKET_LOWER,
    BRACKET_UPPER,
    DAMAGE,
    DAMAGE_MAP,
    DISPLACEMENT,
    EVENTS,
    FORCE,
    FREQUENCY,
    GAIN_A,
    GAIN_B,
    GROWTH_RATE,
    MAX_FREQUENCIES,
    PALETTE,
    PANEL,
    PHASE_PORTRAIT,
    PREDICTED_A,
    SLOPE,
    UNIDENTIFIABLE_COLOR,
)

SINKS = ("spawn", "connect", "serve", "save")


#: Wall seconds the recording collects logged rows before cutting them into
#: chunks (Rerun's default 0.2 s made 3,310 chunks of a 56 s demo, which took
#: > 150 s to stream into a browser): a file needs no latency; a live viewer 1 s.
FLUSH_TICKS = {"save": 10.0, "spawn": 1.0, "connect": 1.0, "serve": 1.0}


#: Bytes at which the recording cuts a chunk before its tick (Rerun's default: 2 MiB).
FLUSH_BYTES = 8 * 1024 * 1024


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


def blueprint() -> rrb.Blueprint:
    """The default layout: time series left, (a, b) plane and limit cycle centre,
    panel, damage map, damage estimate and events right."""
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
                plot("damage map along x: stations (white), level +- sd (blue: identifiable, "
                     "band), found (red; red band: where it may be; orange band at half its "
                     "level: where two parts of it may be), truth (green)", DAMAGE_MAP),
                rrb.BarChartView(name="damage estimate 1 - S_r along x (blue: identifiable, "
                                 "red: best)", origin=f"/{DAMAGE}",
                                 plot_legend=rrb.PlotLegend(visible=False)),
                rrb.TextLogView(name="events", origin=f"/{EVENTS}"),
                row_shares=[2, 3, 2, 2],
            ),
            column_shares=[2, 3, 2],
        ),
        # the views get the room: the blueprint tree and the selection panel took a third
        # of a 1600 x 1000 window, the streams under the timeline a fifth of its height
        # (each opens again from the viewer's buttons; the timeline bar stays)
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed"),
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


def log_styles(recording: rr.RecordingStream) -> None:
    """Static series names and styles (each plot's transform comes with its axes)."""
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
