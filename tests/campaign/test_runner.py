"""A small real campaign: serial (interrupted, then resumed) and on 2 Dask workers agree."""
from __future__ import annotations

import pytest

from bifmorph_nodes.tools.campaign.runner import run_campaign
from bifmorph_nodes.tools.campaign.spec import load_spec
from bifmorph_nodes.tools.campaign.store import read_results
from bifmorph_nodes.tools.campaign.summary import summarize

#: Two cheap scenarios (h = 0.001, b = 0): healthy with 0.1 % sensor noise, and
#: 10 % on the station node; a one-value b grid keeps each worker's warm-up short.
SPEC = {
    "seed": 5, "b_grid": {"low": 0.0, "high": 0.0, "step": 0.5}, "max_time": 1500.0,
    "groups": [{"scenarios": [
        {"control_period": 0.001, "b_values": [0.0], "noise": 6.4e-5, "noise_seed": 3},
        {"control_period": 0.001, "b_values": [0.0],
         "damage": [{"location": 0.5, "width_sections": 1, "level": 0.1}]},
    ]}],
}

def _without_cpu_time(records):
    return [{k: v for k, v in r.items() if k != "cpu_time"} for r in records]


# the suite's 300 s default is for one process; this test starts three under load
@pytest.mark.timeout(900)
def test_two_dask_workers_give_the_serial_results_and_a_resumed_run_skips(tmp_path):
    spec = load_spec(SPEC)
    first = run_campaign(spec, tmp_path / "serial", workers=0, progress=False, limit=1)
    assert first["ran"] == 1
    resumed = run_campaign(spec, tmp_path / "serial", workers=0, progress=False)
    assert (resumed["ran"], resumed["skipped"]) == (1, 1)
    run_campaign(spec, tmp_path / "dask", workers=2, progress=False)
    _, serial = read_results(tmp_path / "serial" / "results.jsonl")
    _, parallel = read_results(tmp_path / "dask" / "results.jsonl")
    assert [r["index"] for r in serial] == [0, 1]
    assert _without_cpu_time(parallel) == _without_cpu_time(serial)

    # physics: the noise-free station point lies within 0.1 % of the sampled-loop
    # prediction (issue 7), which 10 % on the station node moves by ~-10 % (NOTES.md).
    # (The noisy healthy point is only required to exist: with 0.1 % noise the sweep
    # still lands ~2 % short at h = 0.001, which is what campaigns are for.)
    healthy, station = serial
    assert len(healthy["points"]) == 1
    assert len(station["points"]) == 1 and station["points"][0]["agrees"]
    shift = station["predicted"][0] / healthy["predicted"][0] - 1
    assert shift == pytest.approx(-0.099, abs=0.01)
    assert station["estimate"]["detected"]
    summary = summarize(serial)
    assert summary["points"]["found"]["rate"] == 1.0
    assert summary["estimates"]["station_detection_rate"]["rate"] == 1.0


def test_a_stiff_first_crossing_is_recorded_and_the_flutter_mode_predicted():
    """Seed-5151 acceptance scenario 48 (h = 0.001; 28 % over 2 sections at x = 0.43 and
    23 % over 3 at 0.61): the loop's first crossing is a nearly undamped stiff mode aliased
    to ~2984 rad/tau (a = -239.8 at b = 0, growth ~0.002 per time unit at a = -400); the
    sweep measures the flutter mode at -462.5. The prediction must be the flutter mode's,
    checked against the sampled loop's eigenvalues: the band's growth changes sign there."""
    import numpy as np

    from bifmorph_nodes.core.analysis.stability import SampledLoop, eigenvalues
    from bifmorph_nodes.core.models.panel import PanelModel, PanelParameters
    from bifmorph_nodes.tools.campaign.scenario import FLUTTER_BAND_LIMIT, predicted_points
    from bifmorph_nodes.tools.campaign.spec import Damage

    damage = (Damage(0.42757260743497133, 2, 0.27628620107283797),
              Damage(0.6137267994085294, 3, 0.22930914462904006))
    model = PanelModel(PanelParameters(damage=tuple(d.region(80) for d in damage)))
    stiff = {}
    (predicted,) = predicted_points(model, (0.0,), 0.001, {0.0: -462.5}, stiff)
    assert stiff[0.0]["frequency"] > FLUTTER_BAND_LIMIT
    assert stiff[0.0]["a"] == pytest.approx(-239.8, rel=1e-3)
    loop = SampledLoop(0.001, hold="integrator")

    def flutter_band(a):
        z = eigenvalues(model, a, 0.0, loop)
        z = z[np.abs(np.angle(z)) / 0.001 <= FLUTTER_BAND_LIMIT]
        return z[np.argmax(np.abs(z))]

    for a, growing in ((predicted * 0.9999, False), (predicted * 1.0001, True)):
        z = flutter_band(a)
        assert (abs(z) > 1) == growing, (a, z)
        assert np.angle(z) / 0.001 == pytest.approx(30.8, abs=1.0)  # the flutter pair
    assert predicted == pytest.approx(-462.5, rel=1e-3)  # where the sweep found it
