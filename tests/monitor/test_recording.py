"""The recording itself: compact (few chunks), every plot with drawn axes over its data,
the plant's batched trace drawn like the samples it batches.

Issue 16: a 56 s demo's ``monitor.rrd`` held 3,310 chunks and took > 150 s to
open in a browser; the (a, b) plane and the damage view had no axes.
"""
from __future__ import annotations

import math
import time

import numpy as np
import pytest
from conftest import logged, rrd_chunks, rrd_rows, verify_rrd

from bifmorph_nodes.views import axes, buffers, entities, monitor_views
from bifmorph_nodes.views import recording as sinks

H = 0.0005  # control period (DESIGN.md default)
OMEGA = entities.FLUTTER_FREQUENCY


def sine_trace(first_step: int, n: int):
    t = (first_step + np.arange(n)) * H
    return (0.1 * np.sin(OMEGA * t), 0.1 * OMEGA * np.cos(OMEGA * t), -40.0 * np.sin(OMEGA * t))


def open_views(tmp_path, name, **kwargs):
    path = tmp_path / name
    recording, _ = sinks.open_recording(sinks.SinkConfig(kind="save", path=str(path)),
                                        recording_id=f"test-{name}")
    reports = []
    return monitor_views.MonitorViews(recording, problems=buffers.ProblemLog(reports.append),
                              **kwargs), path, reports


def test_a_trace_is_drawn_like_the_samples_and_commands_it_batches(tmp_path):
    batched, _, _ = open_views(tmp_path, "trace.rrd", decimation=7, portrait_samples=500)
    single, _, _ = open_views(tmp_path, "single.rrd", decimation=7, portrait_samples=500)
    for first in range(0, 1000, 200):
        w, slope, force = sine_trace(first, 200)
        batched.trace(first, first * H, H, w, slope, force)
        for i in range(200):
            k = first + i
            single.sensor_sample(k, k * H, w[i], slope[i], H)
            single.actuator_command(k, force[i], 0.0)
    for a, b in ((batched.sensor, single.sensor), (batched.command, single.command)):
        assert len(a) == len(b) == 1000 // 7
        np.testing.assert_allclose(a._times, b._times, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(a._values, b._values)
    np.testing.assert_allclose(batched.portrait.points(), single.portrait.points(), atol=1e-9)
    assert batched.clock.latest == pytest.approx(999 * H)
    for recording in (batched.recording, single.recording):
        sinks.close_recording(recording)


def test_a_malformed_trace_is_counted_not_drawn_wrong(tmp_path):
    monitor, _, reports = open_views(tmp_path, "bad.rrd")
    monitor.trace(0, 0.0, H, [0.0, 1.0], [0.0], [0.0, 0.0])  # short slope: shortest wins
    monitor.trace(10, 10 * H, math.nan, [0.0], [0.0], [0.0])  # no period: nothing drawn
    sinks.close_recording(monitor.recording)
    assert monitor.problems.counts[("plant/trace", "mismatched array lengths")] == 1
    assert monitor.problems.counts[("plant/trace", "empty trace or no control period")] == 1
    assert len(monitor.sensor) == 1 and len(reports) == 2  # the shortest array has one value


@pytest.mark.parametrize("low, high, expected", [
    (-600.0, -380.0, (-600.0, -300.0, 100.0)),  # the healthy boundary's a, b in [-10, 10]
    (-10.0, 10.0, (-10.0, 10.0, 5.0)),
    (0.0, 1.0, (0.0, 1.0, 0.5)),
    (-0.123, 0.118, (-0.2, 0.2, 0.1)),
    (2.0, 2.0, (1.8, 2.2, 0.1)),  # one value: widened by 10 %
])
def test_ticks_are_round_numbers_covering_the_data(low, high, expected):
    start, stop, step = axes.nice_range(low, high)
    assert start <= low and stop >= high
    np.testing.assert_allclose((start, stop, step), expected, rtol=1e-12)
    assert 2 <= round((stop - start) / step) <= 8
    assert axes.tick_text(-0.0, 0.05) == "0" and axes.tick_text(-350.0, 50.0) == "-350"
    assert axes.tick_text(0.15, 0.05) == "0.15" and axes.tick_text(0.5, 0.5) == "0.5"


def test_every_plot_has_axes_over_its_data_and_the_damage_bars_their_x(tmp_path):
    monitor, path, reports = open_views(tmp_path, "axes.rrd")
    w, slope, force = sine_trace(0, 2000)
    monitor.trace(0, 0.0, H, w, slope, force)
    monitor.log_portrait()
    boundary = [(-468.0 + 2.0 * b * b, b) for b in np.linspace(-10.0, 10.0, 41)]
    monitor.predicted_boundary(boundary, "test")
    monitor.boundary_point(1.0, monitor_views.MeasuredPoint(kind="hopf", a=-700.0, b=12.0,
                                                    a_lower=-701.0, a_upper=-699.0,
                                                    amplitude=0.1, scenario="mid10"))
    x = np.linspace(0.0, 1.0, 81)
    monitor.deflection(1.0, x, 0.05 * np.sin(np.pi * x))
    monitor.damage_estimate(1.0, monitor_views.DamageSnapshot(
        method="model-based", locations=(0.75, 0.25, 0.5), levels=(0.02, 0.0, 0.1),
        identifiable=(False, True, True), best_location=0.5, best_level=0.1,
        damage_detected=True))
    sinks.close_recording(monitor.recording)
    assert reports == []
    # the frames cover every value drawn: the point outside the predicted boundary too
    (a0, a1, _), (b0, b1, _) = monitor.axes[entities.AB_PLANE].ticks()
    assert a0 <= -701.0 and a1 >= -268.0 and b0 <= -10.0 and b1 >= 12.0
    (w0, w1, _), (v0, v1, _) = monitor.axes[entities.PHASE_PORTRAIT].ticks()
    assert w0 <= -0.1 and w1 >= 0.1 and v0 <= -0.99 * 0.1 * OMEGA and v1 >= 0.99 * 0.1 * OMEGA
    assert monitor.axes[entities.PANEL].ticks()[0][:2] == (0.0, 1.0)
    verify_rrd(path)
    rows = rrd_rows(path)
    for root in (entities.AB_PLANE, entities.PHASE_PORTRAIT, entities.AMPLITUDE, entities.PANEL):
        # static, redrawn only when the ticks change (the viewer shows the latest)
        redraws = rows[f"/{root}/axes", "LineStrips2D"]
        assert 1 <= redraws <= 2, (root, redraws)
        for part in ("x_ticks", "y_ticks", "titles"):
            assert rows[f"/{root}/axes/{part}", "Points2D"] == redraws, (root, part)
    for entity in ("/damage/levels", "/damage/unidentifiable", "/damage/best"):
        assert rows[entity, "BarChart"] == 1, entity
    assert rows["/signals/displacement", "Scalars"] == 0  # buffered until flush_signals


def drawn_frame(monitor, root: str) -> tuple[float, float]:
    """Width and height of plot ``root``'s frame as drawn (y times its stretch)."""
    (x0, x1, _), (y0, y1, _) = monitor.axes[root].ticks()
    return x1 - x0, (y1 - y0) * monitor.axes[root].display_stretch()


def test_a_plot_keeps_the_shape_of_its_view_however_small_its_data(tmp_path):
    # a map run's deflections are ~1e-3: at the old fixed stretch of 4 the panel view
    # was a flat strip 1/100 as tall as wide
    x = np.linspace(0.0, 1.0, 81)
    aspect = entities.FRAME_ASPECTS[entities.PANEL]
    monitor, path, _ = open_views(tmp_path, "stretch.rrd")
    for t, amplitude in ((1.0, 1e-3), (2.0, 0.05)):
        monitor.deflection(t, x, amplitude * np.sin(np.pi * x))
        width, height = drawn_frame(monitor, entities.PANEL)
        assert height / width == pytest.approx(aspect, rel=1e-9), amplitude
    w, slope, force = sine_trace(0, 2000)
    monitor.trace(0, 0.0, H, w, slope, force)
    monitor.log_portrait()
    width, height = drawn_frame(monitor, entities.PHASE_PORTRAIT)
    portrait = entities.FRAME_ASPECTS[entities.PHASE_PORTRAIT]
    assert height / width == pytest.approx(portrait, rel=1e-9)
    # the limit cycle (w, dw/dtau) = A (sin, omega cos) is drawn round, within the rounding
    # of the frame to ticks
    stretch = monitor.axes[entities.PHASE_PORTRAIT].display_stretch()
    assert 0.6 < OMEGA * stretch < 1.6, OMEGA * stretch
    sinks.close_recording(monitor.recording)
    # the file's transform is the latest one: y flipped and stretched as computed
    transforms = logged(path, entities.PANEL, "Transform3D:scale")
    assert transforms[-1][0][1] == pytest.approx(
        -monitor.axes[entities.PANEL].display_stretch(), rel=1e-6)


def test_a_flat_frame_gets_fewer_numbers_on_its_y_axis(tmp_path):
    # the panel's frame is 0.4 times as tall as wide: six numbers on its y axis (the
    # ticks of a square frame) ran into each other in the web viewer
    x = np.linspace(0.0, 1.0, 81)
    monitor, path, _ = open_views(tmp_path, "flat.rrd")
    monitor.deflection(1.0, x, 0.004 * np.sin(np.pi * x) - 0.001)
    sinks.close_recording(monitor.recording)
    (beside,) = logged(path, f"{entities.PANEL}/axes/y_ticks", "Points2D:positions")
    start, stop, step = axes.nice_range(-0.001, 0.003)  # w's range, a square frame's ticks
    assert round((stop - start) / step) + 1 == 5
    assert len(beside) in (3, 4)


def test_a_fixed_display_scale_holds_whatever_the_data(tmp_path):
    x = np.linspace(0.0, 1.0, 81)
    monitor, path, _ = open_views(tmp_path, "fixed.rrd",
                                  scales=entities.DisplayScales(deflection=4.0))
    monitor.deflection(1.0, x, 1e-3 * np.sin(np.pi * x))
    assert monitor.axes[entities.PANEL].display_stretch() == 4.0
    sinks.close_recording(monitor.recording)
    assert logged(path, entities.PANEL, "Transform3D:scale") == [[[1.0, -4.0, 1.0]]]


def test_a_demo_length_recording_stays_a_few_hundred_chunks(tmp_path):
    """2 wall s of a demo's message mix at 4000 samples/s, sent as the monitor does.

    Rerun's default batching (a chunk per entity every 0.2 s) made ~15
    entities x 10 ticks here, and 3,310 chunks of a 56 s demo; the
    recording's 10 s tick and one send per series every ``send_period`` keep
    a 56 s run at about (28 sends x 3 series + 6 ticks x 20 entities) < 250.
    """
    monitor, path, _ = open_views(tmp_path, "demo.rrd", decimation=10)
    x = np.linspace(0.0, 1.0, 81)
    step, rounds = 0, 20
    for round_index in range(rounds):  # 0.1 wall s each: 400 samples, as at 4000 steps/s
        w, slope, force = sine_trace(step, 400)
        for first in (0, 200):
            monitor.trace(step + first, (step + first) * H, H, w[first:first + 200],
                          slope[first:first + 200], force[first:first + 200])
        t = (step + 400) * H
        step += 400
        for i in range(10):  # shapes and statuses at the plant's rates
            monitor.deflection(t, x, 0.05 * np.sin(np.pi * x) * math.sin(OMEGA * t + i))
        monitor.gains(t, a=-400.0 - round_index, b=0.0, enabled=True, kick_force=0.0,
                      kick_samples=0, sequence=round_index)
        monitor.scheduler_status(t, monitor_views.SchedulerSnapshot(
            phase="bisecting", growth_rate=-0.1, frequencies=(29.0, 34.0), predicted_a=-468.0,
            a_lower=-440.0, a_upper=-470.0, message=f"round {round_index}"))
        monitor.plant_status(t, monitor_views.PlantSnapshot(state="running", scenario="healthy"))
        if round_index % 5 == 4:
            monitor.log_portrait()
        if round_index == rounds - 1:
            monitor.flush_signals()  # send_period 2 s: one send in 2 s
        time.sleep(0.1)
    sinks.close_recording(monitor.recording)
    verify_rrd(path)
    rows = rrd_rows(path)
    assert rows["/signals/displacement", "Scalars"] == step // 10
    entities = len({entity for entity, _ in rows})
    chunks = rrd_chunks(path)
    # one chunk per entity (static ones, the blueprint's and the properties included)
    # and a few for what changed mid-tick: far from the default's ~10 per logged entity
    assert chunks <= 1.5 * entities, (chunks, entities)
