"""Campaign specs (validation, seeded scenarios), the results store (resume) and the figures."""
from __future__ import annotations

import json

import pytest

from bifmorph_nodes.core.validation import ParameterError
from bifmorph_nodes.tools.campaign.spec import load_spec, random_spec
from bifmorph_nodes.tools.campaign.store import ResultStore, read_results
from bifmorph_nodes.tools.campaign.summary import point_statistics, rate


def test_random_scenarios_depend_only_on_seed_and_index():
    small, large = random_spec(5, 0.001, seed=3).scenarios(), random_spec(40, 0.001, seed=3)
    assert large.scenarios()[:5] == small
    other = random_spec(5, 0.001, seed=4).scenarios()
    assert other != small
    for s in large.scenarios():
        assert 0 <= len(s.damage) <= 2 and len(s.b_values) == 3
        assert all(1 <= d.width_sections <= 4 and 0 <= d.level <= 0.3 for d in s.damage)
        assert all(b * 2 == round(b * 2) and -4 <= b <= 4 for b in s.b_values)
        assert s.noise in (0.0, 6.4e-5)
        for d in s.damage:  # the region lies on the panel
            d.region()


def test_station_level_is_the_loss_of_the_sensor_node():
    spec = load_spec({"groups": [{"scenarios": [
        {"b_values": [0.0], "damage": [{"location": 0.5, "width_sections": 2, "level": 0.1},
                                       {"location": 0.49, "width_sections": 1, "level": 0.2}]},
        {"b_values": [0.0], "damage": [{"location": 0.3, "width_sections": 4, "level": 0.1}]},
    ]}]})
    both, away = spec.scenarios()
    assert both.station_level == pytest.approx(1 - 0.9)  # 0.49 +- 1/160 misses x = 0.5
    assert away.station_level == 0.0


def test_expected_cost_ranks_scenarios_as_the_acceptance_campaign_measured():
    """Seed 5151, mean CPU-s per point: 1.7 and 1.8 noise-free at h = 0.0005 and
    0.001, 5.4 and 12.0 with 0.1 % noise; the dearest start first on Dask."""
    spec = load_spec({"groups": [{"scenarios": [
        {"control_period": h, "b_values": [-2.0, 0.0, 2.0][:count], "noise": noise}
        for h, noise, count in ((0.0005, 0.0, 2), (0.001, 0.0, 3), (0.0005, 6.4e-5, 2),
                                (0.001, 6.4e-5, 3), (0.001, 6.4e-5, 1))]}]})
    clean_fine, clean, noisy_fine, noisy, noisy_one = (s.expected_cost for s in spec.scenarios())
    assert noisy > noisy_fine > clean > clean_fine and noisy == pytest.approx(3 * noisy_one)
    assert noisy_fine / 2 == pytest.approx(5.4 / 1.7, rel=0.4)
    assert noisy / 3 == pytest.approx(12.0 / 1.8, rel=0.4)


@pytest.mark.parametrize(("spec", "words"), [
    ({"groups": [{"random": 3, "level": [0.0, 0.9]}]}, ["groups[0].level[1]", "0.9"]),
    ({"groups": [{"random": 3, "colour": 1}]}, ["groups[0]", "colour", "allowed"]),
    ({"groups": [{"scenarios": [{"b_values": [0.25]}]}]},
     ["groups[0].scenarios[0].b_values[0]", "b grid", "0.25"]),
    ({"groups": [{"scenarios": [{"b_values": [0.0], "damage": [
        {"location": 0.99, "width_sections": 4, "level": 0.1}]}]}]},
     ["groups[0].scenarios[0].damage[0]", "inside the panel"]),
    ({"groups": [{"random": 0}]}, ["groups[0].random", ">= 1", "0"]),
    ({"groups": [{"random": 2, "control_period": 0.05}]}, ["control_period", "0.05"]),
    ({"b_grid": {"low": -4, "high": 4, "step": 0.3}, "groups": [{"random": 1}]}, ["b_grid"]),
])
def test_spec_errors_name_the_key_the_value_and_the_rule(spec, words):
    with pytest.raises(ParameterError) as error:
        load_spec(spec)
    for word in words:
        assert word in str(error.value)


def _record(index, **extra):
    return {"index": index, "cpu_time": 1.0, **extra}


def test_store_resumes_skips_done_scenarios_and_drops_a_half_written_line(tmp_path):
    spec = random_spec(4, 0.001, seed=1)
    store = ResultStore(tmp_path, spec)
    store.append(_record(2))
    store.append(_record(0))
    with open(store.path, "a") as file:  # killed while writing scenario 1
        file.write('{"kind": "scenario", "index": 1, "cpu')
    resumed = ResultStore(tmp_path, spec)
    assert [s.index for s in resumed.pending(spec.scenarios())] == [1, 3]
    resumed.append(_record(1))
    header, records = read_results(resumed.path)
    assert header["digest"] == spec.digest
    assert [r["index"] for r in records] == [0, 1, 2]
    assert all(json.loads(line) for line in resumed.path.read_text().splitlines())


def test_store_refuses_a_changed_spec(tmp_path):
    ResultStore(tmp_path, random_spec(4, 0.001, seed=1))
    with pytest.raises(ParameterError, match="different spec"):
        ResultStore(tmp_path, random_spec(4, 0.0005, seed=1))


def _point(a, lower, upper, predicted):
    error = (a - predicted) / abs(predicted)
    return {"a": a, "a_lower": lower, "a_upper": upper, "predicted": predicted,
            "relative_error": error, "covered": lower <= predicted <= upper,
            "agrees": abs(error) <= 1e-3, "confirmed": True}


def test_coverage_bias_and_agreement_are_counted_against_the_prediction():
    records = [
        {"scenario": {"b_values": [0.0, 2.0]},
         "points": [_point(-100.0, -100.2, -99.8, -100.1),     # covers, agrees
                    _point(-101.0, -101.1, -100.9, -100.0)]},  # misses, 1 % off
        {"scenario": {"b_values": [0.0, 1.0]},
         "points": [_point(-99.95, -100.0, -99.9, -100.0)]},   # covers (end), agrees
    ]
    stats = point_statistics(records)
    assert stats["found"]["hits"] == 3 and stats["found"]["n"] == 4
    assert stats["coverage"]["rate"] == pytest.approx(2 / 3)
    assert stats["agree"]["rate"] == pytest.approx(2 / 3)
    expected_bias = (0.1 / 100.1 - 1.0 / 100.0 + 0.05 / 100.0) / 3
    assert stats["bias"] == pytest.approx(expected_bias, rel=1e-9)


def test_wilson_interval_closed_form():
    # Wilson score interval of 9/10 (z = 1.96): [0.5958, 0.9821]
    r = rate(9, 10)
    assert r["low"] == pytest.approx(0.5958, abs=1e-4)
    assert r["high"] == pytest.approx(0.9821, abs=1e-4)
