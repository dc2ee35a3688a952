"""Where a bifmorph recording puts things: entity paths, the timeline, colours, display scales."""
from __future__ import annotations

import math
import zlib
from dataclasses import dataclass

import rerun as rr

from ..core.validation import require_positive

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


DAMAGE_MAP = "damage_map"  # the fused map along the panel (views/damage_map.py)


DAMAGE_MAP_STATIONS = "damage_map/stations"


DAMAGE_MAP_REGIONS = "damage_map/identifiable_regions"


DAMAGE_MAP_ESTIMATE = "damage_map/estimate"


DAMAGE_MAP_ERROR_BARS = "damage_map/estimate/error_bars"


DAMAGE_MAP_FOUND = "damage_map/found"


DAMAGE_MAP_FOUND_BARS = "damage_map/found/error_bars"


DAMAGE_MAP_FOUND_PLACES = "damage_map/found/consistent_locations"


DAMAGE_MAP_FOUND_SPLITS = "damage_map/found/split_locations"


DAMAGE_MAP_TRUTH = "damage_map/truth"


DAMAGE_MAP_TRUTH_MARKS = "damage_map/truth/marks"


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


def scenario_color(scenario: str) -> tuple[int, int, int]:
    """A stable palette colour for a scenario name (same name, same colour in every run)."""
    return PALETTE[zlib.crc32(scenario.encode()) % len(PALETTE)]


def scenario_part(scenario: str) -> str:
    """The entity-path part for a scenario (escaped; ``unnamed`` when empty)."""
    return rr.escape_entity_path_part(scenario or "unnamed")


def is_finite_number(value) -> bool:
    try:
        return math.isfinite(value)
    except TypeError:
        return False


#: Flutter frequency at the healthy Hopf point, b = 0 (rad/tau; NOTES.md: 31.7):
#: dividing dw/dtau by it makes the limit cycle of Figs. 11 and 16 a circle.
FLUTTER_FREQUENCY = 31.7


#: Height over width the frame of each 2D plot aims at when its y stretch is
#: automatic: its view's shape in the default layout of a 1600 x 1000 window
#: (column shares 2:3:2, the panels collapsed), less the room its tick numbers and
#: titles take. The damage map's (0.55): at a square frame 40 % of its view stayed empty.
FRAME_ASPECTS = {AB_PLANE: 0.75, PHASE_PORTRAIT: 0.9, AMPLITUDE: 0.9, PANEL: 0.4,
                 DAMAGE_MAP: 0.55}


@dataclass(frozen=True)
class DisplayScales:
    """Stretch of the y axis of each 2D plot (display only; logged values are unscaled).

    ``None`` (the default of each) stretches y so that the plot's frame, which
    grows with its data, keeps the shape :data:`FRAME_ASPECTS` gives it: the
    small deflections of a map run fill their view as the large ones of a
    subcritical jump do. A number fixes the stretch for the whole run.

    Parameters
    ----------
    b : float or None
        (a, b) plane: b is drawn this many times taller than a (10: for b in
        [-10, 10] the sampled healthy boundary runs over a in about
        [-600, -380], measured with ``core.boundary`` at h = 0.0005).
    velocity : float or None
        Phase portrait: dw/dtau is drawn times this (``1 / FLUTTER_FREQUENCY``
        draws the limit cycle as a circle, as the automatic stretch does).
    deflection : float or None
        Panel shape: w is drawn times this against x in [0, 1].
    amplitude : float or None
        Amplitude along the boundary (Fig. 15): amplitude is drawn times this against b.
    damage_map : float or None
        Damage map: the level is drawn times this against x in [0, 1].
    """

    b: float | None = None
    velocity: float | None = None
    deflection: float | None = None
    amplitude: float | None = None
    damage_map: float | None = None

    def __post_init__(self):
        for name in ("b", "velocity", "deflection", "amplitude", "damage_map"):
            if getattr(self, name) is not None:
                require_positive(f"{name} display scale", getattr(self, name))

    def of(self, root: str) -> float | None:
        """The stretch of plot ``root`` (one of :data:`FRAME_ASPECTS`' keys)."""
        return {AB_PLANE: self.b, PHASE_PORTRAIT: self.velocity, AMPLITUDE: self.amplitude,
                PANEL: self.deflection, DAMAGE_MAP: self.damage_map}[root]
