"""The damage map along the panel as a Rerun 2D plot (issue 15, item 5: the view).

ROS-free: :class:`DamageMapSnapshot` holds plain values (the monitor node
builds it from the detector's map message) and :func:`log_damage_map` draws
it under :data:`~.entities.DAMAGE_MAP`, x in [0, 1] along the panel against
the damage level (stiffness loss 1 - S_r/S_r0):

- the stations as markers on the axis (level 0), labelled with their x;
- the estimate at every candidate location with its error bar, level +- sd,
  blue where the map is identifiable and grey where it is not;
- the identifiable regions as a translucent band along the axis (runs of
  adjacent identifiable candidates, each widened by half the spacing);
- each detected damage in red with its error bars in level and location, its
  consistent locations as a translucent red band at its level, and its split
  locations (where two parts of it may lie) as an orange band at half its level;
- the truth, when known, as green crosses.

Every call draws the whole map at time ``t``; the parts a map lacks (no
truth, no damage found) are cleared, so scrubbing the timeline shows each
map as it was. Malformed values are skipped, counted by the
:class:`~.buffers.ProblemLog` and reported once, as in the other views.
"""
from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import rerun as rr

from ..core.identification.map_result import FoundDamage
from .axes import PlotAxes
from .buffers import ProblemLog, common_length
from .entities import (
    DAMAGE_MAP_ERROR_BARS,
    DAMAGE_MAP_ESTIMATE,
    DAMAGE_MAP_FOUND,
    DAMAGE_MAP_FOUND_BARS,
    DAMAGE_MAP_FOUND_PLACES,
    DAMAGE_MAP_FOUND_SPLITS,
    DAMAGE_MAP_REGIONS,
    DAMAGE_MAP_STATIONS,
    DAMAGE_MAP_TRUTH,
    DAMAGE_MAP_TRUTH_MARKS,
    DAMAGED_COLOR,
    DEFAULT_BAR_WIDTH,
    HEALTHY_COLOR,
    IDENTIFIABLE_COLOR,
    UNIDENTIFIABLE_COLOR,
    is_finite_number,
)

#: Source name of the map's problems in the :class:`ProblemLog`.
SOURCE = "detector/map"
#: Colour of the station markers (light grey: the viewer's background is dark).
STATION_COLOR = (235, 235, 235)
#: The identifiable band: the estimate's blue, translucent so markers show through.
REGION_COLOR = (*IDENTIFIABLE_COLOR, 90)
#: Marker and line sizes in UI points (negative radii in Rerun: independent of the zoom).
MARKER_RADIUS = -3.5
STATION_RADIUS = -6.0
FOUND_RADIUS = -6.0
BAR_RADIUS = -1.0
REGION_RADIUS = -7.0
#: A found damage's consistent locations (translucent red) and split ones (orange: they
#: sit at half its level, where a red band would read as another damage).
PLACES_COLOR = (*DAMAGED_COLOR, 110)
SPLIT_COLOR = (255, 150, 40, 150)
PLACES_RADIUS = -4.0
#: Half the width of a truth cross, as a fraction of the candidate spacing.
CROSS_FRACTION = 0.4


@dataclass(frozen=True)
class DamageMapSnapshot:
    """What the damage-map view shows (plain values; the fields of the detector's map).

    Parameters
    ----------
    locations : sequence of float
        Candidate locations x along the panel.
    levels, level_std : sequence of float
        The map's level and its standard deviation at each candidate.
    identifiable : sequence of bool
        Whether the map resolves the level at each candidate.
    stations : sequence of float
        Positions of the stations whose points the map fuses.
    damages : sequence of FoundDamage
        The damages the detector reports (empty: none found).
    truth : sequence of (location, level)
        The true damages when known (a scenario); empty when not known.
    scenario : str
        Name shown in labels and the event line.
    """

    locations: Sequence[float] = ()
    levels: Sequence[float] = ()
    level_std: Sequence[float] = ()
    identifiable: Sequence[bool] = ()
    stations: Sequence[float] = ()
    damages: Sequence[FoundDamage] = ()
    truth: Sequence[tuple[float, float]] = ()
    scenario: str = ""


def _pct(value: float) -> str:
    return f"{100.0 * value:.3g} %" if is_finite_number(value) else "nan"


def describe(snapshot: DamageMapSnapshot) -> str:
    """One line for the events view: the damages found (level +- sd at x +- sd), the truth."""
    found = "; ".join(
        f"{_pct(d.level)} +- {_pct(d.level_std)} at x = {d.location:.4g} +- "
        f"{d.location_std:.2g}" for d in snapshot.damages) or "no damage"
    text = (f"damage map ({snapshot.scenario or 'unnamed'}, stations "
            f"{', '.join(f'{x:g}' for x in snapshot.stations) or 'none'}): {found}")
    if snapshot.truth:
        text += "; truth " + ", ".join(f"{_pct(level)} at x = {x:.4g}"
                                       for x, level in snapshot.truth)
    return text


def identifiable_regions(locations: Sequence[float], identifiable: Sequence[bool]
                         ) -> list[tuple[float, float]]:
    """Runs of adjacent identifiable candidates as ``(x_start, x_end)`` intervals.

    Each run reaches half the spacing beyond its outer candidates (a lone
    candidate gets :data:`DEFAULT_BAR_WIDTH`, one section at m = 80), clipped
    to the panel [0, 1].

    Parameters
    ----------
    locations : sequence of float
        Candidate locations, in any order.
    identifiable : sequence of bool
        One flag per location.
    """
    order = np.argsort(np.asarray(locations, dtype=float), kind="stable")
    x = np.asarray(locations, dtype=float)[order]
    flags = np.asarray(identifiable, dtype=bool)[order]
    if x.size == 0:
        return []
    gaps = np.diff(x)
    half = 0.5 * (gaps[gaps > 0].min() if (gaps > 0).any() else DEFAULT_BAR_WIDTH)
    regions, start = [], None
    for index, flag in enumerate(flags):
        if flag and start is None:
            start = index
        if start is not None and (not flag or index == len(flags) - 1):
            stop = index if flag else index - 1
            regions.append((max(0.0, x[start] - half), min(1.0, x[stop] + half)))
            start = None
    return regions


def _runs(candidates: np.ndarray, chosen: Sequence[float]) -> list[tuple[float, float]]:
    """Runs of the ``chosen`` candidates along x, each widened by half the spacing."""
    picked = {round(float(v), 9) for v in chosen if is_finite_number(v)}
    return identifiable_regions(candidates, [round(float(v), 9) in picked for v in candidates])


def _finite_pairs(source: str, problems: ProblemLog, pairs, what: str) -> list:
    good = [pair for pair in pairs if all(map(is_finite_number, pair))]
    if len(good) < len(pairs):
        problems.note(source, f"non-finite {what}")
    return good


def _log_or_clear(recording: rr.RecordingStream, path: str, archetype) -> None:
    """Log ``archetype``, or clear ``path`` when it is None (this map has none of it)."""
    recording.log(path, archetype if archetype is not None else rr.Clear(recursive=False))


def log_damage_map(recording: rr.RecordingStream, snapshot: DamageMapSnapshot, *,
                   axes: PlotAxes, problems: ProblemLog) -> None:
    """Draw one damage map at the recording's current time (see the module docstring).

    Parameters
    ----------
    recording : rerun.RecordingStream
        Its time must be set by the caller (the map's sim time).
    snapshot : DamageMapSnapshot
    axes : PlotAxes
        The plot's axes (root :data:`~.entities.DAMAGE_MAP`), grown over what is drawn.
    problems : ProblemLog
        Where malformed input is counted.
    """
    n = common_length(SOURCE, problems, locations=snapshot.locations, levels=snapshot.levels,
                      level_std=snapshot.level_std, identifiable=snapshot.identifiable)
    candidates = [(float(x), float(level), float(sd), bool(flag)) for x, level, sd, flag in zip(
        snapshot.locations[:n], snapshot.levels[:n], snapshot.level_std[:n],
        snapshot.identifiable[:n], strict=True)]
    candidates = [c for c in candidates if is_finite_number(c[0]) and is_finite_number(c[1])]
    if len(candidates) < n:
        problems.note(SOURCE, "non-finite location or level")
    if not candidates:
        problems.note(SOURCE, "no candidate locations")
    stations = _finite_pairs(SOURCE, problems, [(x, 0.0) for x in snapshot.stations],
                             "station position")
    truth = _finite_pairs(SOURCE, problems, [tuple(map(float, t)) for t in snapshot.truth],
                          "truth")
    damages = [d for d in snapshot.damages
               if is_finite_number(d.location) and is_finite_number(d.level)]
    if len(damages) < len(snapshot.damages):
        problems.note(SOURCE, "non-finite damage location or level")

    x = np.array([c[0] for c in candidates])
    spacing = np.diff(np.sort(x))
    cross = CROSS_FRACTION * (spacing[spacing > 0].min() if (spacing > 0).any()
                              else DEFAULT_BAR_WIDTH)

    def bar(low, high):  # a finite error bar, or none
        return [low, high] if all(is_finite_number(v) for v in (*low, *high)) else None

    colors = [IDENTIFIABLE_COLOR if c[3] else UNIDENTIFIABLE_COLOR for c in candidates]
    error_bars = [(bar((c[0], c[1] - c[2]), (c[0], c[1] + c[2])), color)
                  for c, color in zip(candidates, colors, strict=True)]
    error_bars = [(strip, color) for strip, color in error_bars if strip is not None]
    found_bars = [strip for d in damages for strip in (
        bar((d.location, d.level - d.level_std), (d.location, d.level + d.level_std)),
        bar((d.location - d.location_std, d.level), (d.location + d.location_std, d.level)))
        if strip is not None]
    regions = identifiable_regions(x, [c[3] for c in candidates])
    # each found damage's runs of consistent candidates at its level, of split ones at half
    places = [[(start, d.level), (stop, d.level)]
              for d in damages for start, stop in _runs(x, d.consistent_locations)]
    splits = [[(start, d.level / 2), (stop, d.level / 2)]
              for d in damages for start, stop in _runs(x, d.split_locations)]

    axes.include([(0.0, 0.0), (1.0, 0.0)])  # the panel spans x in [0, 1]
    axes.include([(c[0], c[1]) for c in candidates] + [p for s, _ in error_bars for p in s]
                 + [p for s in found_bars for p in s] + truth)
    axes.draw(recording)

    label = snapshot.scenario or "unnamed"
    _log_or_clear(recording, DAMAGE_MAP_STATIONS, rr.Points2D(
        stations, colors=[STATION_COLOR], radii=[STATION_RADIUS],
        labels=[f"station {s[0]:g}" for s in stations], show_labels=True) if stations else None)
    _log_or_clear(recording, DAMAGE_MAP_REGIONS, rr.LineStrips2D(
        [[(start, 0.0), (stop, 0.0)] for start, stop in regions], colors=[REGION_COLOR],
        radii=[REGION_RADIUS], draw_order=-5.0, labels=["identifiable"])
        if regions else None)
    _log_or_clear(recording, DAMAGE_MAP_ESTIMATE, rr.Points2D(
        [(c[0], c[1]) for c in candidates], colors=colors, radii=[MARKER_RADIUS],
        labels=[f"{label}: x = {c[0]:.4g}, level {_pct(c[1])} +- {_pct(c[2])}"
                f"{'' if c[3] else ' (not identifiable)'}" for c in candidates],
        show_labels=False) if candidates else None)
    _log_or_clear(recording, DAMAGE_MAP_ERROR_BARS, rr.LineStrips2D(
        [s for s, _ in error_bars], colors=[c for _, c in error_bars], radii=[BAR_RADIUS])
        if error_bars else None)
    _log_or_clear(recording, DAMAGE_MAP_FOUND, rr.Points2D(
        [(d.location, d.level) for d in damages], colors=[DAMAGED_COLOR], radii=[FOUND_RADIUS],
        labels=[f"{_pct(d.level)} at x = {d.location:.4g}" for d in damages],
        show_labels=True) if damages else None)
    _log_or_clear(recording, DAMAGE_MAP_FOUND_BARS, rr.LineStrips2D(
        found_bars, colors=[DAMAGED_COLOR], radii=[2.0 * BAR_RADIUS]) if found_bars else None)
    for path, runs, color in ((DAMAGE_MAP_FOUND_PLACES, places, PLACES_COLOR),
                              (DAMAGE_MAP_FOUND_SPLITS, splits, SPLIT_COLOR)):
        # no labels: one per run crowded the found damages' own (the view's name says)
        _log_or_clear(recording, path, rr.LineStrips2D(
            runs, colors=[color], radii=[PLACES_RADIUS], draw_order=-4.0) if runs else None)
    _log_or_clear(recording, DAMAGE_MAP_TRUTH, rr.Points2D(
        truth, colors=[HEALTHY_COLOR], radii=[MARKER_RADIUS],
        labels=[f"truth {_pct(level)} at x = {xt:.4g}" for xt, level in truth],
        show_labels=False) if truth else None)
    _log_or_clear(recording, DAMAGE_MAP_TRUTH_MARKS, rr.LineStrips2D(
        [[(xt - cross, level - cross), (xt + cross, level + cross)] for xt, level in truth]
        + [[(xt - cross, level + cross), (xt + cross, level - cross)] for xt, level in truth],
        colors=[HEALTHY_COLOR], radii=[2.0 * BAR_RADIUS]) if truth else None)
