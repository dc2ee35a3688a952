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
    damage_map : float
        Damage map: the level is drawn times this against x in [0, 1] (1.5: its frame,
        levels -0.1 to 0.3, is about 1.7 times as wide as tall, the shape of its view in
        the default layout of a 1600 x 1000 window; at 2.5 the square frame left 40 % of
        that view's width empty).
    """

    b: float = 10.0
    velocity: float = 1.0 / FLUTTER_FREQUENCY
    deflection: float = 4.0
    amplitude: float = 100.0
    damage_map: float = 1.5

    def __post_init__(self):
        for name in ("b", "velocity", "deflection", "amplitude", "damage_map"):
            require_positive(f"{name} display scale", getattr(self, name))
