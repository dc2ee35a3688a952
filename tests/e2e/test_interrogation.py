"""End to end: the whole node set as separate processes, talking over DDS.

Three interrogations run once per test session, one after the other, each
on its own ROS domain: the healthy panel over five b values, 10 % one-section
stiffness loss at x = 1/2, and 10 % at x = 1/4. (Run concurrently, three
loops and their schedulers and detectors overcommit the two cores here: a
plant then waits over its 1 s command timeout now and then and goes SAFE,
which is the right answer of the plant and the wrong test of the sweep.)
Every assertion compares with independent numbers: the core's eigenvalue
prediction for the same sampled loop, and the damage put into the plant.

The control period is 0.001 (not the default 0.0005) to halve the samples
per time unit; the predictions are for that same sampled loop.
"""
from __future__ import annotations

import math

import pytest

from bifmorph_msgs.msg import PlantStatus
from bifmorph_nodes.bag.reader import open_bag
from bifmorph_nodes.cli.demo import predicted_points
from bifmorph_nodes.core.models.panel import section_damage
from bifmorph_nodes.tools.session import run_interrogation

PERIOD = 0.001
HEALTHY_B = [-4.0, -2.0, 0.0, 2.0, 4.0]
MID_B = [-2.0, 2.0]
QUARTER_B = [0.0]
#: High-rate topics left out of the end-to-end bags (the example bags in bags/ keep them).
SAMPLE_TOPICS = (r"(/rosout|/parameter_events|.*/plant/shape|.*/sensor/sample"
                 r"|.*/actuator/command|/clock)")
#: The plant's hard displacement limit (config/bifmorph.yaml).
HARD_LIMIT = 1.0
RUNS = {
    "healthy": ("healthy", HEALTHY_B),
    "mid10": ("mid10", MID_B),
    "quarter10": ("quarter10", QUARTER_B),
}

pytestmark = [pytest.mark.timeout(900), pytest.mark.slow]


@pytest.fixture(scope="session")
def interrogations(tmp_path_factory, ros_domain_pool):
    """Run the three scenarios in turn; returns {name: (SessionResult, run_dir)}."""
    results = {}
    errors = []

    def run(name, scenario, b_values, domain_id, run_dir):
        try:
            results[name] = (run_interrogation(
                scenario, overrides={
                    "scheduler.b_values": b_values, "plant.control_period": PERIOD,
                    "recorder.bag_name": str(run_dir / "bag"),
                    # the plant's status carries the running max of |w| over the whole
                    # panel at every step: recording it (not every sample) bounds |w|
                    # over the whole run at a fraction of the recorder's cost
                    "recorder.exclude": SAMPLE_TOPICS},
                without=("monitor",), output_dir=run_dir, timeout=800,
                domain_id=domain_id, progress=lambda m: None), run_dir)
        except Exception as error:  # reported by the tests
            errors.append(f"{name}: {error!r}")

    for (name, (scenario, b_values)), domain_id in zip(RUNS.items(), ros_domain_pool(3),
                                                         strict=True):
        run(name, scenario, b_values, domain_id, tmp_path_factory.mktemp(name))
    assert not errors, errors
    return results


def _predicted(truth, b):
    return predicted_points(truth, [b], PERIOD)[0]


def _model_based(result):
    return result.estimates["model-based"]


@pytest.mark.parametrize("name", list(RUNS))
def test_every_sweep_completes_and_every_node_exits_cleanly(interrogations, name):
    result, run_dir = interrogations[name]
    logs = {p.name: p.read_text()[-2000:] for p in run_dir.glob("*.log")}
    assert result.phase == "done", logs.get("scheduler.log")
    assert not result.timed_out
    assert len(result.points) == len(RUNS[name][1])
    assert set(result.exit_codes.values()) == {0}, (result.exit_codes, logs)
    assert result.plant_faults == []


def test_healthy_hopf_point_at_b0_matches_the_sampled_loop_prediction(interrogations):
    result, _ = interrogations["healthy"]
    point = next(p for p in result.points if p["b"] == 0.0)
    predicted = _predicted((), 0.0)
    assert abs(point["a"] - predicted) / abs(predicted) < 0.005
    assert point["a_lower"] <= predicted <= point["a_upper"] or \
        abs(point["a"] - predicted) / abs(predicted) < 0.001
    assert point["subcritical"], "the designed jump was not observed"
    assert math.isclose(point["frequency"], 31.0, rel_tol=0.03)  # flutter pair at h = 0.001


def test_healthy_boundary_over_five_b_matches_the_prediction(interrogations):
    result, _ = interrogations["healthy"]
    measured = {p["b"]: p["a"] for p in result.points}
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
    for b, point in ((p["b"], p) for p in interrogations["mid10"][0].points):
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
