"""End to end: the whole node set as separate processes, talking over DDS.

Four interrogations run once per test session, each on its own ROS domain, in
two lanes side by side (:data:`LANES`): one lockstep loop keeps about one core
busy, its plant and controller waiting on each other, so two loops use the two
cores here; a stall of either is no fault with the plant's
:data:`COMMAND_TIMEOUT`, and lockstep gives the same points at any speed. Three are small planned
interrogations (issue 15): the paper's flutter points at x = 1/2 and a few
divergence (pitchfork) points at stations 1/4 and 1/2, so the single-station
assertions stay and the detector's damage map of the whole panel is checked too:

* healthy: flutter points at five b and the pitchfork at 1/4 (b = 0); no damage
  anywhere on the map;
* mid10: 10 % one-section stiffness loss at x = 1/2, flutter points at b = -2, 2 only;
* quarter10: 10 % at x = 1/4, the flutter point at b = 0 and the two pitchforks;
  the map locates it within +-0.025 with a level of 0.10 +- 0.02;
* multiple: the paper's multiple case, 20 % at 1/2 + 10 % at 1/4, pitchforks only
  (cheaper than flutter points: ~25 s each here, a flutter point ~55 s) at 1/4 and 1/2
  (b = 0, 5) and 3/4 (b = 0), five points for two damages (each a level and a location,
  one degree of freedom left); the map finds both.

Every assertion compares with independent numbers: the core's eigenvalue
prediction for the same sampled loop at the point's own station and kind, and
the damage put into the plant.

The control period is 0.001 (not the default 0.0005) to halve the samples
per time unit; the predictions are for that same sampled loop. The pitchfork
points are swept to a coarse tolerance (:data:`PITCHFORK_TOLERANCE`), enough
for the map's assertions.
"""
from __future__ import annotations

import math
import threading

import pytest

from bifmorph_msgs.msg import BoundaryPoint, DamageMap, PlantStatus
from bifmorph_nodes.bag.reader import open_bag
from bifmorph_nodes.cli.demo import predicted_points
from bifmorph_nodes.core.analysis.boundary import pitchfork_point
from bifmorph_nodes.core.analysis.stability import SampledLoop
from bifmorph_nodes.core.models.panel import PanelModel, PanelParameters, section_damage
from bifmorph_nodes.tools.session import run_interrogation

PERIOD = 0.001
HEALTHY_B = [-4.0, -2.0, 0.0, 2.0, 4.0]
MID_B = [-2.0, 2.0]
QUARTER_B = [0.0]
MULTIPLE_B: list[float] = []
#: The paper's station, where the flutter (Hopf) points are swept.
FLUTTER_STATION = 0.5
#: Relative bracket width of the pitchfork points. Sigma of a point is
#: tolerance / (2 x 1.96) of |a|; on the station's node 10 % loss moves a* by
#: -9.1 %, so the level's sd is ~ tolerance / 3.6 = 0.0014: 14 times inside the
#: +-0.02 asked, and the node's peak (the neighbours move a* by far less) keeps
#: the location on it. Five times the sweep's default, as the 2-entry plan test had.
PITCHFORK_TOLERANCE = 5e-3
#: The plant's SAFE state after its command timeout is the answer to a loop that
#: stalls in wall time; a loaded machine stalls now and then (tests/e2e/test_determinism.py).
COMMAND_TIMEOUT = 30.0
#: High-rate topics left out of the end-to-end bags (the example bags in bags/ keep them).
SAMPLE_TOPICS = (r"(/rosout|/parameter_events|.*/plant/shape|.*/sensor/sample"
                 r"|.*/actuator/command|/clock)")
#: The plant's hard displacement limit (config/bifmorph.yaml).
HARD_LIMIT = 1.0
#: Pitchfork entries (station, b) of each run after its flutter points.
PITCHFORKS = {
    "healthy": [(0.25, 0.0)],
    "mid10": [],
    "quarter10": [(0.25, 0.0), (0.5, 0.0)],
    "multiple": [(0.25, 0.0), (0.25, 5.0), (0.5, 0.0), (0.5, 5.0), (0.75, 0.0)],
}
RUNS = {
    "healthy": ("healthy", HEALTHY_B),
    "mid10": ("mid10", MID_B),
    "quarter10": ("quarter10", QUARTER_B),
    "multiple": ("multiple", MULTIPLE_B),
}
#: The truth of each scenario (config/scenario_<name>.yaml), for the predictions.
TRUTH = {
    "healthy": (),
    "mid10": (section_damage(0.5, 0.10),),
    "quarter10": (section_damage(0.25, 0.10),),
    "multiple": (section_damage(0.5, 0.20), section_damage(0.25, 0.10)),
}


def pitchfork_a(truth, station: float, b: float) -> float:
    """The core's pitchfork a* of the true panel at ``station`` (exact, every sampled loop)."""
    panel = PanelModel(PanelParameters(damage=tuple(truth), sensor_location=station,
                                       actuator_location=station))
    return pitchfork_point(panel, b, SampledLoop(PERIOD, hold="integrator")).a


def plan_overrides(name: str) -> dict:
    """The scheduler's plan of run ``name``: its flutter points at x = 1/2, then its
    pitchforks, each approached from its healthy a* (a planner's ``expected_a``)."""
    pitchforks = PITCHFORKS[name]
    if not pitchforks:
        return {}
    flutter = RUNS[name][1]
    stations = [FLUTTER_STATION] * len(flutter) + [x for x, _ in pitchforks]
    return {
        "plant.stations": sorted(set(stations)),
        "scheduler.stations": stations,
        "scheduler.b_values": flutter + [b for _, b in pitchforks],
        "scheduler.kinds": ["hopf"] * len(flutter) + ["pitchfork"] * len(pitchforks),
        "scheduler.tolerances": [0.0] * len(flutter) + [PITCHFORK_TOLERANCE] * len(pitchforks),
        "scheduler.expected_a": [0.0] * len(flutter) + [pitchfork_a((), x, b)
                                                        for x, b in pitchforks],
    }


def entries(name: str) -> list[tuple[float, int, float]]:
    """(station, kind, b) of every point run ``name`` must give, in plan order."""
    return ([(FLUTTER_STATION, BoundaryPoint.KIND_HOPF, b) for b in RUNS[name][1]]
            + [(x, BoundaryPoint.KIND_PITCHFORK, b) for x, b in PITCHFORKS[name]])


#: Runs of each lane, one after the other; the lanes run side by side, balanced by
#: cost (a flutter point ~55 s here, a pitchfork ~25 s: healthy ~300 s, the others ~340 s).
LANES = (("healthy",), ("mid10", "quarter10", "multiple"))
#: The four runs happen in the first test's setup (measured here, two loaded cores:
#: 6 min for healthy alone).
pytestmark = [pytest.mark.timeout(1800), pytest.mark.slow]


@pytest.fixture(scope="session")
def interrogations(tmp_path_factory, ros_domain_pool):
    """Run the four scenarios, the :data:`LANES` side by side; returns
    {name: (SessionResult, run_dir)}."""
    results = {}
    errors = []

    def run(name, scenario, b_values, domain_id, run_dir):
        try:
            results[name] = (run_interrogation(
                scenario, overrides={
                    "scheduler.b_values": b_values, "plant.control_period": PERIOD,
                    "plant.command_timeout": COMMAND_TIMEOUT,
                    "recorder.bag_name": str(run_dir / "bag"),
                    # the plant's status carries the running max of |w| over the whole
                    # panel at every step: recording it (not every sample) bounds |w|
                    # over the whole run at a fraction of the recorder's cost
                    "recorder.exclude": SAMPLE_TOPICS, **plan_overrides(name)},
                without=("monitor",), output_dir=run_dir, timeout=800,
                domain_id=domain_id, progress=lambda m: None), run_dir)
        except Exception as error:  # reported by the tests
            errors.append(f"{name}: {error!r}")

    domains = dict(zip(RUNS, ros_domain_pool(len(RUNS)), strict=True))
    directories = {name: tmp_path_factory.mktemp(name) for name in RUNS}

    def lane(names):
        for name in names:
            run(name, *RUNS[name], domains[name], directories[name])

    threads = [threading.Thread(target=lane, args=(names,), name=f"lane-{i}")
               for i, names in enumerate(LANES)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert sorted(n for names in LANES for n in names) == sorted(RUNS)
    assert not errors, errors
    return results


def _predicted(truth, b):
    return predicted_points(truth, [b], PERIOD)[0]


def _flutter_points(result) -> list[dict]:
    """The run's flutter points (at x = 1/2): the single-station estimate's."""
    return [p for p in result.points if p["kind"] == BoundaryPoint.KIND_HOPF]


def _model_based(result):
    return result.estimates["model-based"]


@pytest.mark.parametrize("name", list(RUNS))
def test_every_sweep_completes_and_every_node_exits_cleanly(interrogations, name):
    result, run_dir = interrogations[name]
    logs = {p.name: p.read_text()[-2000:] for p in run_dir.glob("*.log")}
    assert result.phase == "done", logs.get("scheduler.log")
    assert not result.timed_out
    assert len(result.points) == len(entries(name))
    assert set(result.exit_codes.values()) == {0}, (result.exit_codes, logs)
    assert result.plant_faults == []


@pytest.mark.parametrize("name", [n for n in RUNS if PITCHFORKS[n]])
def test_every_point_is_tagged_with_its_station_and_kind_and_lies_at_its_prediction(
        interrogations, name):
    """A point measured at the wrong station or of the wrong kind misses its own
    station's prediction by far (the flutter point at 1/2 is a = -461.6, the pitchfork
    at 1/4 +57.45, at 1/2 +30.42)."""
    result, run_dir = interrogations[name]
    got = [(p["station_position"], p["kind"], p["b"]) for p in result.points]
    assert got == entries(name)
    for point in result.points:
        assert point["sensor_location"] == point["actuator_location"] == \
            point["station_position"]
        if point["kind"] == BoundaryPoint.KIND_PITCHFORK:
            expected = pitchfork_a(TRUTH[name], point["station_position"], point["b"])
            assert abs(point["a"] - expected) <= 2 * PITCHFORK_TOLERANCE * abs(expected), \
                (point, expected)
        else:
            expected = _predicted(TRUTH[name], point["b"])
            assert abs(point["a"] - expected) / abs(expected) < 0.005, (point, expected)
    # the plant moved the collocated pair from the flutter station to the first pitchfork's
    assert f"station x=0.5 -> x={PITCHFORKS[name][0][0]:g}" in (run_dir / "plant.log").read_text()


def _map(name, interrogations) -> dict:
    result, _ = interrogations[name]
    damage_map = result.damage_map
    assert damage_map is not None, "the detector published no damage map"
    assert damage_map["status"] == DamageMap.STATUS_OK, damage_map["reason"]
    assert damage_map["points_used"] == len(result.points)
    assert sorted(damage_map["stations"]) == sorted({x for x, _, _ in entries(name)})
    return damage_map


def test_healthy_map_has_no_damage_anywhere(interrogations):
    damage_map = _map("healthy", interrogations)
    assert not damage_map["damage_detected"], damage_map["summary"]
    assert damage_map["damages"] == []
    # and it could have seen one: both stations' nodes are identifiable
    for station in (0.25, 0.5):
        i = min(range(len(damage_map["locations"])),
                key=lambda k: abs(damage_map["locations"][k] - station))
        assert damage_map["identifiable"][i], (station, damage_map["summary"])


def test_quarter_panel_damage_is_located_and_graded_by_the_map(interrogations):
    damage_map = _map("quarter10", interrogations)
    assert len(damage_map["damages"]) == 1, damage_map["summary"]
    damage = damage_map["damages"][0]
    assert abs(damage["location"] - 0.25) <= 0.025, damage_map["summary"]
    assert abs(damage["level"] - 0.10) <= 0.02, damage_map["summary"]


def test_both_damages_of_the_multiple_case_are_found(interrogations):
    damage_map = _map("multiple", interrogations)
    found = sorted((d["location"], d["level"]) for d in damage_map["damages"])
    assert len(found) == 2, damage_map["summary"]
    for (x, level), (x_true, level_true) in zip(found, [(0.25, 0.10), (0.5, 0.20)],
                                                strict=True):
        assert abs(x - x_true) <= 0.025, damage_map["summary"]
        assert abs(level - level_true) <= 0.02, damage_map["summary"]


def test_healthy_hopf_point_at_b0_matches_the_sampled_loop_prediction(interrogations):
    result, _ = interrogations["healthy"]
    point = next(p for p in _flutter_points(result) if p["b"] == 0.0)
    predicted = _predicted((), 0.0)
    assert abs(point["a"] - predicted) / abs(predicted) < 0.005
    assert point["a_lower"] <= predicted <= point["a_upper"] or \
        abs(point["a"] - predicted) / abs(predicted) < 0.001
    assert point["subcritical"], "the designed jump was not observed"
    assert math.isclose(point["frequency"], 31.0, rel_tol=0.03)  # flutter pair at h = 0.001


def test_healthy_boundary_over_five_b_matches_the_prediction(interrogations):
    result, _ = interrogations["healthy"]
    measured = {p["b"]: p["a"] for p in _flutter_points(result)}
    assert sorted(measured) == HEALTHY_B
    for b, a in measured.items():
        predicted = _predicted((), b)
        assert abs(a - predicted) / abs(predicted) < 0.005, (b, a, predicted)
    # the boundary moves to more negative a with b (Fig. 13's slope)
    assert [measured[b] for b in HEALTHY_B] == sorted(measured.values(), reverse=True)


def test_healthy_panel_reports_no_damage(interrogations):
    estimate = _model_based(interrogations["healthy"][0])
    assert not estimate["damage_detected"], estimate["summary"]
    identifiable = [level for level, ok in zip(estimate["levels"], estimate["identifiable"],
                                               strict=True) if ok]
    assert identifiable, "no location is identifiable from five b values"
    assert max(abs(level) for level in identifiable) <= 0.02
    assert "healthy" not in estimate["summary"].lower() or all(estimate["identifiable"])


def test_mid_panel_damage_is_found_with_level_and_location(interrogations):
    estimate = _model_based(interrogations["mid10"][0])
    assert estimate["damage_detected"], estimate["summary"]
    assert abs(estimate["best_level"] - 0.10) <= 0.02, estimate["summary"]
    located = abs(estimate["best_location"] - 0.5) <= 0.05
    assert located or any(abs(x - 0.5) < 1e-9 for x in estimate["identifiable_set"]), \
        estimate["summary"]
    for b, point in ((p["b"], p) for p in _flutter_points(interrogations["mid10"][0])):
        predicted = _predicted((section_damage(0.5, 0.10),), b)
        assert abs(point["a"] - predicted) / abs(predicted) < 0.005


def test_quarter_panel_damage_is_not_reported_as_healthy(interrogations):
    result, _ = interrogations["quarter10"]
    estimate = _model_based(result)
    quarter = min(range(len(estimate["locations"])),
                  key=lambda i: abs(estimate["locations"][i] - 0.25))
    if estimate["damage_detected"]:
        # measured precisely enough to see it: then 1/4 must be among the candidates
        assert any(abs(x - 0.25) <= 0.05 for x in estimate["identifiable_set"])
    else:
        assert not estimate["identifiable"][quarter], estimate["summary"]
        assert "not identifiable" in estimate["summary"]
    assert "healthy" not in estimate["summary"].lower()


@pytest.mark.parametrize("name", list(RUNS))
def test_displacement_never_exceeded_the_hard_limit_over_the_whole_bag(interrogations, name):
    result, run_dir = interrogations[name]
    statuses = [m.decoded for m in open_bag(run_dir / "bag").messages(decode=True)
                if m.type == "bifmorph_msgs/msg/PlantStatus"]
    assert len(statuses) > 100
    # the status of the last step covers the whole run: max_abs_displacement is the
    # running maximum of |w| over every node of the panel, updated at every step
    assert statuses[-1].step >= 0.9 * result.steps
    assert max(s.max_abs_displacement for s in statuses) < HARD_LIMIT
    assert all(s.state != PlantStatus.STATE_TRIPPED for s in statuses)
