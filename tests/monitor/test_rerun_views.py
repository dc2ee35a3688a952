"""The monitor's Rerun views on hand-built values: every view lands in the .rrd with its rows.

Each test writes an .rrd in tmp_path and reads it back with the ``rerun`` CLI
(``rrd verify`` for a finished, loadable file; ``rrd print`` for rows per entity).
"""

from __future__ import annotations

import math
import socket
import time

import numpy as np
import pytest
import rerun as rr
import rerun.blueprint as rrb
from conftest import rrd_rows, verify_rrd

from bifmorph_nodes.core.validation import ParameterError
from bifmorph_nodes.views import boundary_jobs, buffers, entities, monitor_views
from bifmorph_nodes.views import recording as sinks

H = 0.0005  # control period (DESIGN.md default)


def save(tmp_path, name="views.rrd"):
    path = tmp_path / name
    recording, where = sinks.open_recording(sinks.SinkConfig(kind="save", path=str(path)),
                                            recording_id=f"test-{name}")
    assert str(path) in where
    return recording, path


def make_views(recording, reports=None, **kwargs):
    reports = [] if reports is None else reports
    problems = buffers.ProblemLog(reports.append)
    return monitor_views.MonitorViews(recording, problems=problems, **kwargs), reports


def test_every_view_is_written_with_the_rows_fed_in(tmp_path):
    recording, path = save(tmp_path)
    monitor, reports = make_views(recording, portrait_samples=400)
    monitor.plant_status(0.0, monitor_views.PlantSnapshot(state="running", mode="lockstep",
                                                  scenario="mid10"))
    n = 1000
    omega = entities.FLUTTER_FREQUENCY
    for k in range(n):
        t = k * H
        monitor.sensor_sample(k, t, 0.1 * math.sin(omega * t), 0.3 * math.cos(omega * t), H)
        monitor.actuator_command(k, -468.0 * 0.1 * math.sin(omega * t), 0.0)
        if k % 300 == 299:
            monitor.flush_signals()
    monitor.flush_signals()
    monitor.log_portrait()
    monitor.gains(0.1, a=-400.0, b=0.0, enabled=True, kick_force=0.0, kick_samples=0,
                  sequence=1)
    monitor.gains(0.2, a=-450.0, b=0.0, enabled=True, kick_force=0.01, kick_samples=5,
                  sequence=2)
    monitor.scheduler_status(0.2, monitor_views.SchedulerSnapshot(
        phase="bisecting", strategy="flutter-margin", a=-450.0, b=0.0, b_count=5,
        growth_rate=-0.05, frequencies=(28.0, 33.0), predicted_a=-468.0, a_lower=-440.0,
        a_upper=-470.0, message="probe"))
    monitor.plant_status(0.3, monitor_views.PlantSnapshot(state="safe", mode="lockstep",
                                                  scenario="mid10", fault="timeout"))
    x = np.linspace(0.0, 1.0, 81)
    monitor.deflection(0.3, x, 0.05 * np.sin(np.pi * x))
    for index, (scenario, a) in enumerate((("healthy", -466.1), ("mid10", -420.0),
                                           ("mid10", -430.0))):
        monitor.boundary_point(0.4, monitor_views.MeasuredPoint(
            kind="hopf", a=a, b=float(index), a_lower=a - 1.0, a_upper=a + 1.0,
            frequency=31.7, amplitude=0.12, subcritical=True, scenario=scenario, index=index))
    locations = (0.25, 0.5, 0.75)
    monitor.damage_estimate(0.5, monitor_views.DamageSnapshot(
        method="model-based", scenario="mid10", locations=locations, levels=(0.0, 0.1, 0.0),
        level_std=(0.05, 0.01, 0.05), identifiable=(False, True, False), best_location=0.5,
        best_location_std=0.02, best_level=0.1, best_level_std=0.01, damage_detected=True,
        points_used=3, summary="10 % at x = 0.5"))
    monitor.predicted_boundary([(-468.0, -1.0), (-467.0, 0.0), (-466.0, 1.0)], "test")
    monitor.damaged_fit(0.5, [(-421.0, -1.0), (-420.0, 0.0)], "fit")
    sinks.close_recording(recording)

    verify_rrd(path)
    rows = rrd_rows(path)
    assert rows["/signals/displacement", "Scalars"] == n
    assert rows["/signals/slope", "Scalars"] == n
    assert rows["/signals/force", "Scalars"] == n
    assert rows["/gains/a", "Scalars"] == 2 and rows["/gains/b", "Scalars"] == 2
    for entity, archetype in (
            ("/scheduler/growth_rate", "Scalars"), ("/scheduler/frequency/0", "Scalars"),
            ("/scheduler/frequency/1", "Scalars"), ("/gains/predicted_a", "Scalars"),
            ("/gains/bracket_lower", "Scalars"), ("/gains/bracket_upper", "Scalars"),
            ("/panel/deflection", "LineStrips2D"), ("/phase_portrait/mid10", "LineStrips2D"),
            ("/ab_plane/healthy_predicted", "LineStrips2D"),
            ("/ab_plane/damaged_fit", "LineStrips2D"), ("/damage/levels", "BarChart"),
            ("/damage/unidentifiable", "BarChart"), ("/damage/best", "BarChart"),
            ("/events/scheduler", "TextLog"),
            ("/events/detector", "TextLog"), ("/events/monitor", "TextLog"),
            ("/ab_plane", "Transform3D"), ("/signals/force", "SeriesLines")):
        assert rows[entity, archetype] >= 1, (entity, archetype, sorted(rows))
    assert rows["/events/plant", "TextLog"] == 2  # running, then safe with a fault
    assert rows["/events/controller", "TextLog"] == 2  # enabled, then a kick
    assert rows["/ab_plane/measured/healthy", "Points2D"] == 1
    assert rows["/ab_plane/measured/mid10", "Points2D"] == 2  # redrawn with each point
    assert rows["/ab_plane/intervals/mid10", "LineStrips2D"] == 2
    assert rows["/amplitude/mid10", "Points2D"] == 2
    assert rows["/events/boundary", "TextLog"] == 3
    assert rows["/scheduler/frequency/2", "Scalars"] == 0
    assert reports == []


def test_column_batches_send_one_chunk_per_entity_per_flush(tmp_path):
    recording, path = save(tmp_path)
    batch = buffers.ColumnBatch(("a/x", "a/y"))
    for k in range(25):
        batch.append(k * H, float(k), -float(k))
        if len(batch) == 10:
            assert batch.flush(recording) == 10
    assert len(batch) == 5 and batch.flush(recording) == 5 and batch.flush(recording) == 0
    assert batch.sent == 25
    sinks.close_recording(recording)
    verify_rrd(path)
    rows = rrd_rows(path)
    assert rows["/a/x", "Scalars"] == 25 and rows["/a/y", "Scalars"] == 25


def test_decimation_keeps_every_nth_sample(tmp_path):
    recording, _ = save(tmp_path)
    monitor, _ = make_views(recording, decimation=4)
    for k in range(100):
        monitor.sensor_sample(k, k * H, 0.0, 0.0, H)
        monitor.actuator_command(k, 0.0, 0.0)
    assert len(monitor.sensor) == 25 and len(monitor.command) == 25
    sinks.close_recording(recording)


def test_phase_portrait_velocity_is_the_central_difference_of_a_sine():
    # w = A sin(wt): the central difference over +-d h is A w cos(wt) sinc(w d h).
    amplitude, omega = 0.12, entities.FLUTTER_FREQUENCY
    half = round(buffers.DIFFERENCE_HALF_SPAN / H)
    portrait = buffers.PhasePortrait(samples=100)
    for k in range(150):
        portrait.append(k, k * H, amplitude * math.sin(omega * k * H))
    points = portrait.points()
    assert len(points) == 100 - 2 * half  # the window's ends have no centred difference
    t = np.arange(50 + half, 150 - half) * H
    w, velocity = points.T
    np.testing.assert_allclose(w, amplitude * np.sin(omega * t), atol=1e-15)
    x = omega * half * H
    np.testing.assert_allclose(velocity, amplitude * omega * np.cos(omega * t) * np.sin(x) / x,
                               atol=1e-9 * amplitude * omega)


def test_phase_portrait_draws_the_noisy_limit_cycle_as_a_thin_ring():
    # the smeared band: a one-sample difference of w with noise 1e-3 scatters
    # dw/dtau by sqrt(2) 1e-3 / h = 2.8, i.e. 0.09 on the drawn scale against a radius 0.12
    amplitude, omega, noise = 0.12, entities.FLUTTER_FREQUENCY, 1e-3
    rng = np.random.default_rng(3)
    portrait = buffers.PhasePortrait(samples=800)
    t = np.arange(800) * H
    w = amplitude * np.sin(omega * t) + noise * rng.standard_normal(800)
    portrait.extend(np.arange(800), t, w)
    w_drawn, velocity = portrait.points().T
    radius = np.hypot(w_drawn, velocity / omega)
    # centred over +-8 samples the scatter is 16x smaller: 5.6 % of the radius
    assert np.std(radius) < 0.05 * amplitude
    assert abs(np.mean(radius) - amplitude) < 0.05 * amplitude


def test_phase_portrait_skips_gaps_and_non_finite_samples():
    half = round(buffers.DIFFERENCE_HALF_SPAN / H)
    portrait = buffers.PhasePortrait(samples=1000)
    steps = [k for k in range(4 * half) if k != half]  # lost sample: a run of 3 half-spans
    for k in steps:
        portrait.append(k, k * H, math.nan if k == 0 else float(k))
    points = portrait.points()
    assert len(points) == (3 * half - 1) - 2 * half  # the run after the gap, minus its ends
    np.testing.assert_allclose(points[:, 1], 1.0 / H)  # w = k: slope 1 per sample


def test_sim_clock_places_stamps_and_commands():
    clock = buffers.SimClock()
    assert clock.from_stamp(1.7e9) == 0.0  # wall clock before any sim time
    assert clock.observe_sample(100, 0.05, H) == 0.05
    assert clock.at_step(98, 0.0) == pytest.approx(0.05 - 2 * H)
    assert clock.from_stamp(0.04) == 0.04
    assert clock.from_stamp(1.7e9) == 0.05 and clock.from_stamp(0.0) == 0.05
    assert clock.observe(math.nan) == 0.05  # a NaN sim time keeps the latest


def test_malformed_input_is_drawn_where_possible_counted_and_reported_once(tmp_path):
    recording, path = save(tmp_path)
    monitor, reports = make_views(recording)
    for k in range(3):
        monitor.sensor_sample(k, k * H, math.nan, 0.0, H)
        monitor.actuator_command(k, math.inf, 0.0)
    monitor.flush_signals()
    monitor.deflection(0.0, [0.0, 0.5, 1.0], [0.0, 0.1])  # mismatched lengths
    monitor.deflection(0.0, [0.0, 0.25, 0.5, 0.75, 1.0], [0.0, 0.1, math.nan, 0.1, 0.0])
    monitor.deflection(0.0, [], [])
    monitor.boundary_point(0.0, monitor_views.MeasuredPoint(kind="hopf", a=math.nan, b=0.0))
    monitor.damage_estimate(0.0, monitor_views.DamageSnapshot(
        method="model-based", locations=(0.25, 0.5, 0.75), levels=(0.0, 0.1),
        level_std=(0.01,), identifiable=()))
    monitor.damage_estimate(0.0, monitor_views.DamageSnapshot(method="model-less"))
    monitor.scheduler_status(0.0, monitor_views.SchedulerSnapshot(phase="idle"))  # NaN = none: fine
    monitor.gains(0.0, a=math.nan, b=0.0, enabled=False, kick_force=0.0, kick_samples=0,
                  sequence=0)
    monitor.predicted_boundary([(math.nan, 0.0)], "broken")
    sinks.close_recording(recording)
    counts = monitor.problems.counts
    assert counts[("sensor/sample", "non-finite values")] == 3
    assert counts[("actuator/command", "non-finite force")] == 3
    assert counts[("plant/shape", "mismatched array lengths")] == 1
    assert counts[("plant/shape", "non-finite values")] == 1
    assert counts[("plant/shape", "empty shape")] == 1
    assert counts[("boundary/points", "non-finite a or b")] == 1
    assert counts[("detector/estimate", "mismatched array lengths")] == 1
    assert counts[("detector/estimate", "short identifiable")] == 1
    assert counts[("detector/estimate", "no locations")] == 1
    assert counts[("controller/gains", "non-finite gain")] == 1
    assert counts[("monitor", "predicted boundary has fewer than two points")] == 1
    assert len(reports) == len(counts)  # each kind reported once
    assert "sensor/sample: non-finite values x3" in monitor.problems.summary()
    verify_rrd(path)
    rows = rrd_rows(path)
    assert rows["/signals/displacement", "Scalars"] == 3  # NaN kept: a gap in the plot
    assert rows["/panel/deflection", "LineStrips2D"] == 2  # mismatched and broken shapes
    assert rows["/damage/levels", "BarChart"] == 1


def test_damage_estimate_allows_a_fit_only_for_one_confident_damage():
    estimate = monitor_views.DamageSnapshot(method="model-based", best_location=0.5, best_level=0.1,
                                    damage_detected=True)
    assert estimate.allows_fit
    for change in ({"damage_detected": False}, {"low_confidence": True},
                   {"best_location": math.nan}, {"best_level": 0.0}, {"best_location": 1.0}):
        values = {**estimate.__dict__, **change}
        assert not monitor_views.DamageSnapshot(**values).allows_fit, change


def test_sink_config_names_the_bad_value():
    with pytest.raises(ParameterError, match="sink must be one of .*got 'file'"):
        sinks.SinkConfig(kind="file")
    with pytest.raises(ParameterError, match="grpc_port must lie in"):
        sinks.SinkConfig(kind="serve", grpc_port=0)
    with pytest.raises(ParameterError, match="b display scale"):
        entities.DisplayScales(b=0.0)


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def test_serve_sink_starts_grpc_and_web_viewer_headless():
    sink = sinks.SinkConfig(kind="serve", grpc_port=free_port(), web_port=free_port())
    recording, where = sinks.open_recording(sink, recording_id="test-serve")
    assert f":{sink.grpc_port}" in where and f"http://localhost:{sink.web_port}" in where
    with socket.create_connection(("127.0.0.1", sink.web_port), timeout=5.0):
        pass
    recording.log("x", rr.Scalars(1.0))
    sinks.close_recording(recording)


def blueprint_views(node):
    """Every view under a blueprint container, depth first."""
    for item in getattr(node, "contents", None) or ():
        if isinstance(item, rrb.Container):
            yield from blueprint_views(item)
        else:
            yield item


def shown_by(view, path: str) -> bool:
    queries = [view.contents] if isinstance(view.contents, str) else view.contents
    for query in queries:
        query = query.replace("$origin", str(view.origin).rstrip("/"))
        if query == path or (query.endswith("/**") and path.startswith(query[:-2])):
            return True
    return False


def test_blueprint_shows_every_logged_entity_in_a_view_of_the_right_kind():
    layout = sinks.blueprint()
    all_views = list(blueprint_views(layout.root_container))
    e = entities
    expected = {
        rrb.TimeSeriesView: (e.DISPLACEMENT, e.SLOPE, e.FORCE, e.GAIN_A, e.GAIN_B, e.PREDICTED_A,
                             e.BRACKET_LOWER, e.BRACKET_UPPER, e.GROWTH_RATE, f"{e.FREQUENCY}/0"),
        rrb.Spatial2DView: (e.HEALTHY_BOUNDARY, f"{e.MEASURED_POINTS}/healthy",
                            f"{e.MEASURED_INTERVALS}/healthy", e.DAMAGED_BOUNDARY,
                            f"{e.AMPLITUDE}/healthy", f"{e.PHASE_PORTRAIT}/healthy",
                            e.DEFLECTION, e.DAMAGE_MAP_STATIONS, e.DAMAGE_MAP_REGIONS,
                            e.DAMAGE_MAP_ESTIMATE, e.DAMAGE_MAP_ERROR_BARS, e.DAMAGE_MAP_FOUND,
                            e.DAMAGE_MAP_FOUND_BARS, e.DAMAGE_MAP_FOUND_PLACES,
                            e.DAMAGE_MAP_FOUND_SPLITS, e.DAMAGE_MAP_TRUTH, e.DAMAGE_MAP_TRUTH_MARKS,
                            *(f"{root}/axes/x_ticks" for root in (
                                e.AB_PLANE, e.PHASE_PORTRAIT, e.AMPLITUDE, e.PANEL,
                                e.DAMAGE_MAP))),
        rrb.BarChartView: (e.DAMAGE_LEVELS, e.DAMAGE_UNIDENTIFIABLE, e.DAMAGE_BEST),
        rrb.TextLogView: (e.SCHEDULER_EVENTS, e.PLANT_EVENTS, e.CONTROLLER_EVENTS,
                          e.BOUNDARY_EVENTS, e.DETECTOR_EVENTS, e.MONITOR_EVENTS),
    }
    for kind, paths in expected.items():
        for path in paths:
            assert any(isinstance(view, kind) and shown_by(view, f"/{path}")
                       for view in all_views), (kind.__name__, path)
    names = [str(view.name) for view in all_views]
    assert len(names) == len(set(names)) == 13  # 6 time series, 6 plots, the events


def test_boundary_jobs_report_results_and_errors_without_raising():
    def compute(request):
        if request.label == "bad":
            raise ValueError("no Hopf point")
        return [(-1.0, 0.0), (-2.0, 1.0)]

    jobs = boundary_jobs.BoundaryJobs(compute)
    jobs.submit(boundary_jobs.BoundaryRequest(label="good"))
    jobs.submit(boundary_jobs.BoundaryRequest(label="bad"))
    (good, status_good, points), (bad, status_bad, message) = jobs.poll()
    assert (good.label, status_good, points) == ("good", "ok", [(-1.0, 0.0), (-2.0, 1.0)])
    assert (bad.label, status_bad, message) == ("bad", "error", "ValueError: no Hopf point")
    assert jobs.poll() == []


def test_boundary_job_in_a_child_process_matches_the_core_in_process():
    # m = 8, continuous loop: a fraction of a second, so the process round trip is what is tested.
    request = boundary_jobs.BoundaryRequest(panel={"sections": 8}, control_period=0.0,
                                    b_range=(-1.0, 1.0))
    expected = boundary_jobs.compute_boundary(request)
    jobs = boundary_jobs.BoundaryJobs()
    jobs.submit(request)
    deadline = time.monotonic() + 30.0
    done = []
    while not done and time.monotonic() < deadline:
        done = jobs.poll()
        time.sleep(0.05)
    jobs.close()
    assert len(done) == 1, "the boundary process did not answer within 30 s"
    _, status, points = done[0]
    assert status == "ok", points
    assert points == expected
