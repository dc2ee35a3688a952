"""The soak's verdicts on synthetic series: a trend counts only beyond its noise,
and a rate drift is blamed on the nodes unless the machine explains it."""
from __future__ import annotations

import numpy as np
import pytest

from bifmorph_nodes.tools.soak import SOAK_NODES, Trend, _cpu_series, drift_owner

MINUTES = np.linspace(2.0, 30.0, 169)


def _series(slope, noise, seed=0, mean=100.0):
    rng = np.random.default_rng(seed)
    return mean + slope * (MINUTES - MINUTES.mean()) + noise * rng.standard_normal(MINUTES.size)


def test_a_trend_within_the_noise_does_not_count():
    assert not Trend.fit(MINUTES, _series(0.0, 1.0)).significant
    # a statistically clear but tiny slope (0.3 % over the run) is below the 1 % floor
    assert not Trend.fit(MINUTES, _series(0.3 / 28, 0.01)).significant


def test_a_clear_trend_counts_with_its_change_over_the_run():
    trend = Trend.fit(MINUTES, _series(0.5, 1.0))
    assert trend.significant
    assert trend.change == pytest.approx(0.5 * 28, rel=0.05)
    assert trend.slope_per_minute == pytest.approx(0.5, rel=0.05)


def _cpu(**slopes):
    """CPU trends: nodes in us per step (~100), the others in cores (~0.3)."""
    def series(name, slope, seed):
        return (_series(slope, 0.01, seed, mean=0.3) if name == "others" else
                _series(slope, 1.0, seed))
    names = (*SOAK_NODES, "others")
    return {name: Trend.fit(MINUTES, series(name, slopes.get(name, 0.0), i))
            for i, name in enumerate(names)}


def test_drift_owner():
    falling = Trend.fit(MINUTES, _series(-2.0, 1.0, mean=2000.0))
    assert drift_owner(Trend.fit(MINUTES, _series(0.0, 1.0)), _cpu()) == "none"
    # the machine got busier (+0.28 cores) and the nodes' cost per step stayed:
    # the machine's
    assert drift_owner(falling, _cpu(others=0.01)) == "machine"
    # a clear but tiny change of the others (+0.03 cores) explains nothing
    assert drift_owner(falling, _cpu(others=0.001)) == "nodes"
    # a node's cost per step rose: the nodes', whatever the machine did
    assert drift_owner(falling, _cpu(others=0.01, plant=0.5)) == "nodes"
    # nothing explains it: the nodes'
    assert drift_owner(falling, _cpu()) == "nodes"


def test_cpu_series_is_per_step_and_the_others_exclude_the_nodes_and_the_soak():
    # 10 s samples: 20,000 steps each; plant 0.6 core, controller 0.4, scheduler 0.2,
    # the soak itself 0.05, the machine 1.75 cores busy in all -> others 0.5
    t = np.arange(6) * 10.0
    samples = [{"t": ti, "step": 20000 * i, "plant_cpu": 6.0 * i, "controller_cpu": 4.0 * i,
                "scheduler_cpu": 2.0 * i, "soak_cpu": 0.5 * i, "machine_busy": 17.5 * i}
               for i, ti in enumerate(t)]
    series = _cpu_series(samples)
    np.testing.assert_allclose(series["plant"], 300.0)
    np.testing.assert_allclose(series["controller"], 200.0)
    np.testing.assert_allclose(series["others"], 0.5)
    np.testing.assert_allclose(series["minute"], t[1:] / 60)
