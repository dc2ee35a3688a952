"""The damage-map view (issue 15, item 5) on hand-built maps, read back from an .rrd.

Each test logs through :class:`MonitorViews` into an .rrd in tmp_path and
reads the logged arrays back with ``rerun.chunk.RrdReader``: the positions
drawn must be the values fed in (level +- sd for the error bars, the
identifiable runs widened by half the spacing for the band).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import logged, rrd_rows, verify_rrd

from bifmorph_nodes.core.identification.map_result import FoundDamage
from bifmorph_nodes.views import buffers, entities, monitor_views
from bifmorph_nodes.views import recording as sinks
from bifmorph_nodes.views.damage_map import (
    DamageMapSnapshot,
    identifiable_regions,
)

#: The issue's multiple-damage case: 20 % at x = 1/2 and 10 % at x = 1/4, on
#: candidates every 1/8 with stations at 1/4, 1/2 and 3/4.
LOCATIONS = (0.125, 0.25, 0.375, 0.5, 0.625, 0.75, 0.875)
LEVELS = (0.004, 0.098, 0.0, 0.203, 0.0, 0.001, 0.02)
STDS = (0.03, 0.006, 0.004, 0.005, 0.004, 0.006, 0.03)
FLAGS = (False, True, True, True, True, True, False)
STATIONS = (0.25, 0.5, 0.75)
FOUND = (FoundDamage(location=0.25, location_std=0.0125, level=0.098, level_std=0.006,
                     consistent_locations=(0.25, 0.375), split_locations=(0.125, 0.375, 0.5)),
         FoundDamage(location=0.5, location_std=0.0, level=0.203, level_std=0.005,
                     consistent_locations=(0.5,)))
TRUTH = ((0.25, 0.10), (0.5, 0.20))


def record(tmp_path, *snapshots, name="map.rrd"):
    """Log each snapshot at t = 1, 2, ...; return the file and the problems reported."""
    path = tmp_path / name
    recording, _ = sinks.open_recording(sinks.SinkConfig(kind="save", path=str(path)),
                                        recording_id=f"test-{name}")
    reports = []
    views = monitor_views.MonitorViews(recording, problems=buffers.ProblemLog(reports.append))
    for index, snapshot in enumerate(snapshots):
        views.damage_map(float(index + 1), snapshot)
    sinks.close_recording(recording)
    verify_rrd(path)
    return path, reports


def test_the_map_draws_stations_estimates_error_bars_regions_damages_and_truth(tmp_path):
    path, reports = record(tmp_path, DamageMapSnapshot(
        locations=LOCATIONS, levels=LEVELS, level_std=STDS, identifiable=FLAGS,
        stations=STATIONS, damages=FOUND, truth=TRUTH, scenario="both"))
    assert reports == []
    e = entities
    (stations,) = logged(path, e.DAMAGE_MAP_STATIONS, "Points2D:positions")
    np.testing.assert_allclose(stations, [(x, 0.0) for x in STATIONS], atol=1e-7)
    (estimate,) = logged(path, e.DAMAGE_MAP_ESTIMATE, "Points2D:positions")
    np.testing.assert_allclose(estimate, np.column_stack((LOCATIONS, LEVELS)), atol=1e-7)
    (colors,) = logged(path, e.DAMAGE_MAP_ESTIMATE, "Points2D:colors")
    blue, grey = (int.from_bytes(bytes((*c, 255)), "big") for c in (
        e.IDENTIFIABLE_COLOR, e.UNIDENTIFIABLE_COLOR))
    assert colors == [blue if flag else grey for flag in FLAGS]
    (bars,) = logged(path, e.DAMAGE_MAP_ERROR_BARS, "LineStrips2D:strips")
    expected = [[(x, level - sd), (x, level + sd)] for x, level, sd in zip(
        LOCATIONS, LEVELS, STDS, strict=True)]
    np.testing.assert_allclose(bars, expected, atol=1e-7)
    # identifiable 0.25 ... 0.75, spacing 1/8: one band from 0.1875 to 0.8125 along level 0
    (band,) = logged(path, e.DAMAGE_MAP_REGIONS, "LineStrips2D:strips")
    np.testing.assert_allclose(band, [[(0.1875, 0.0), (0.8125, 0.0)]], atol=1e-7)
    (found,) = logged(path, e.DAMAGE_MAP_FOUND, "Points2D:positions")
    np.testing.assert_allclose(found, [(0.25, 0.098), (0.5, 0.203)], atol=1e-7)
    (found_bars,) = logged(path, e.DAMAGE_MAP_FOUND_BARS, "LineStrips2D:strips")
    np.testing.assert_allclose(found_bars, [  # level bars of both, the location bar of one
        [(0.25, 0.092), (0.25, 0.104)], [(0.2375, 0.098), (0.2625, 0.098)],
        [(0.5, 0.198), (0.5, 0.208)], [(0.5, 0.203), (0.5, 0.203)]], atol=1e-7)
    # where each may be: runs of its candidates widened by half the spacing (1/16), at its
    # level; where two parts of the first may be, at half its level (0.125 and 0.375-0.5)
    (places,) = logged(path, e.DAMAGE_MAP_FOUND_PLACES, "LineStrips2D:strips")
    np.testing.assert_allclose(places, [[(0.1875, 0.098), (0.4375, 0.098)],
                                        [(0.4375, 0.203), (0.5625, 0.203)]], atol=1e-7)
    (splits,) = logged(path, e.DAMAGE_MAP_FOUND_SPLITS, "LineStrips2D:strips")
    np.testing.assert_allclose(splits, [[(0.0625, 0.049), (0.1875, 0.049)],
                                        [(0.3125, 0.049), (0.5625, 0.049)]], atol=1e-7)
    (truth,) = logged(path, e.DAMAGE_MAP_TRUTH, "Points2D:positions")
    np.testing.assert_allclose(truth, TRUTH, atol=1e-7)
    (transform,) = logged(path, e.DAMAGE_MAP, "Transform3D:scale")  # y flipped
    assert transform[0][0] == 1.0 and transform[0][1] < 0.0
    (titles,) = logged(path, f"{e.DAMAGE_MAP}/axes/titles", "Points2D:labels")
    assert titles == ["x", "damage level"]
    (events,) = logged(path, e.DETECTOR_EVENTS, "TextLog:text")
    assert "9.8 % +- 0.6 % at x = 0.25" in events[0] and "truth 10 % at x = 0.25" in events[0]


def test_the_drawn_frame_has_the_shape_of_its_view_in_the_default_layout(tmp_path):
    # the view is ~1.7 times as wide as tall on a 1600 x 1000 window (column share 2 of 7,
    # row share 3 of 9); the square frame at a fixed display scale of 2.5 left 40 % of it
    # empty
    path, _ = record(tmp_path, DamageMapSnapshot(
        locations=LOCATIONS, levels=LEVELS, level_std=STDS, identifiable=FLAGS,
        stations=STATIONS, damages=FOUND, truth=TRUTH, scenario="both"))
    (transform,) = logged(path, entities.DAMAGE_MAP, "Transform3D:scale")
    scale_x, scale_y, _ = transform[0]
    (strips,) = logged(path, f"{entities.DAMAGE_MAP}/axes", "LineStrips2D:strips")
    frame = np.array(strips[0])  # the frame comes first, then the ticks
    width, height = np.ptp(frame, axis=0) * np.abs([scale_x, scale_y])
    assert 1.4 <= width / height <= 2.2, (width, height)


def test_a_later_map_without_truth_or_damage_clears_them(tmp_path):
    healthy = DamageMapSnapshot(locations=LOCATIONS, levels=(0.0,) * 7, level_std=STDS,
                                identifiable=FLAGS, stations=STATIONS, scenario="healthy")
    path, reports = record(tmp_path, DamageMapSnapshot(
        locations=LOCATIONS, levels=LEVELS, level_std=STDS, identifiable=FLAGS,
        stations=STATIONS, damages=FOUND, truth=TRUTH), healthy)
    assert reports == []
    rows = rrd_rows(path)
    for entity in (entities.DAMAGE_MAP_FOUND, entities.DAMAGE_MAP_FOUND_BARS,
                   entities.DAMAGE_MAP_FOUND_PLACES, entities.DAMAGE_MAP_FOUND_SPLITS,
                   entities.DAMAGE_MAP_TRUTH, entities.DAMAGE_MAP_TRUTH_MARKS):
        assert rows[f"/{entity}", "Clear"] == 1, (entity, sorted(rows))
    assert rows[f"/{entities.DAMAGE_MAP_ESTIMATE}", "Points2D"] == 2
    assert rows[f"/{entities.DAMAGE_MAP_ESTIMATE}", "Clear"] == 0
    assert "no damage" in logged(path, entities.DETECTOR_EVENTS, "TextLog:text")[-1][0]


def test_malformed_values_are_skipped_and_reported_once(tmp_path):
    bad = DamageMapSnapshot(locations=(0.25, math.nan, 0.5), levels=(0.1, 0.0, 0.0, 0.3),
                            level_std=(0.01, 0.01, math.nan), identifiable=(True, True, True),
                            stations=(0.5, math.inf),
                            damages=(FoundDamage(math.nan, math.nan, 0.1, math.nan, ()),))
    path, reports = record(tmp_path, bad, bad)
    kinds = " | ".join(reports)
    for kind in ("mismatched array lengths", "non-finite location or level",
                 "non-finite station position", "non-finite damage location or level"):
        assert kinds.count(kind) == 1, (kind, reports)
    (estimate, _) = logged(path, entities.DAMAGE_MAP_ESTIMATE, "Points2D:positions")
    np.testing.assert_allclose(estimate, [(0.25, 0.1), (0.5, 0.0)], atol=1e-7)
    (bars, _) = logged(path, entities.DAMAGE_MAP_ERROR_BARS, "LineStrips2D:strips")
    np.testing.assert_allclose(bars, [[(0.25, 0.09), (0.25, 0.11)]], atol=1e-7)  # sd NaN: none
    (stations, _) = logged(path, entities.DAMAGE_MAP_STATIONS, "Points2D:positions")
    np.testing.assert_allclose(stations, [(0.5, 0.0)])


@pytest.mark.parametrize(("flags", "expected"), [
    # given in the order of LOCATIONS_UNSORTED: x = 0.75, 0.125, 0.5, 0.25
    ((True, True, False, True), [(0.0625, 0.3125), (0.6875, 0.8125)]),
    ((False, False, False, False), []),
    ((True, True, True, True), [(0.0625, 0.8125)]),
    ((False, True, False, False), [(0.0625, 0.1875)]),
])
def test_identifiable_regions_are_runs_along_x_widened_by_half_the_spacing(flags, expected):
    regions = identifiable_regions((0.75, 0.125, 0.5, 0.25), flags)
    assert len(regions) == len(expected)
    np.testing.assert_allclose(np.reshape(regions, (-1, 2)), np.reshape(expected, (-1, 2)))


def test_identifiable_regions_are_clipped_to_the_panel():
    # spacing 0.48: the run 0.02 ... 0.98 would reach 0.24 beyond both ends
    np.testing.assert_allclose(identifiable_regions((0.02, 0.5, 0.98), (True,) * 3),
                               [(0.0, 1.0)])
