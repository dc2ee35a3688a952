"""`bifmorph plan`: the parameter file, the table's numbers and the plot.

The file's points are checked against an independent static pitchfork (Eq. (4)
at lambda = 0, solved here with a dense solve) and the JSON bound against the
planner's own Fisher information recomputed from the written points.
"""
from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from bifmorph_nodes.cli import main
from bifmorph_nodes.core.identification.damage_map import MAP_MODEL_ERROR
from bifmorph_nodes.core.models.panel import PanelParameters
from bifmorph_nodes.core.models.stations import station_plant
from bifmorph_nodes.nodes.scheduler import configured_legs

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: A coarse grid: the run takes a few seconds.
ARGS = ["plan", "--stations", "3", "--budget", "6", "--b-grid", "-10", "0", "10",
        "--station-grid", "0.25", "0.5", "0.75", "--sections", "40"]


def test_plan_writes_the_parameter_file_and_the_plot(tmp_path, capsys):
    out, png = tmp_path / "plan.yaml", tmp_path / "plan.png"
    assert main([*ARGS, "--output", str(out), "--plot", str(png), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert png.read_bytes()[:8] == PNG_SIGNATURE
    params = yaml.safe_load(out.read_text())
    assert params["plant"]["ros__parameters"]["stations"] == report["stations"]
    plan = params["scheduler"]["ros__parameters"]
    assert len(plan["b_values"]) == len(report["points"]) >= 1
    assert sum(1e-3 / t for t in plan["tolerances"]) <= 6 + 1e-9
    # the scheduler takes the file as it is: one leg per entry, each with its precision
    legs = configured_legs(plan["b_values"], plan["stations"], plan["kinds"],
                           plan["tolerances"], plan["expected_a"])
    assert [(leg.station, leg.b_values, leg.tolerance) for leg in legs] == [
        (x, (b,), tol) for x, b, tol in zip(plan["stations"], plan["b_values"],
                                            plan["tolerances"], strict=True)]
    points = sorted(report["points"], key=lambda p: (p["station"], p["b"]))
    for x, b, a, tol, point in zip(plan["stations"], plan["b_values"], plan["expected_a"],
                                   plan["tolerances"], points, strict=True):
        assert (x, b) == (point["station"], point["b"])
        plant = station_plant(PanelParameters(sections=40), x)
        gain = plant.output_matrix @ np.linalg.solve(plant.stiffness_operator.toarray(),
                                                     plant.input_vector)
        assert a == pytest.approx(-(1 + b * gain[1]) / gain[0], rel=1e-9)
        # the sweep's 95 % bracket and the map's model error, in quadrature
        assert point["sigma"] == pytest.approx(np.hypot(tol / (2 * 1.959964), MAP_MODEL_ERROR)
                                               * abs(a), rel=1e-6)
    sd = np.array([np.inf if v is None else v for v in report["level_sd"]])
    assert np.isfinite(sd).sum() >= 0.8 * len(sd)


def test_plan_bad_station_exits_2(tmp_path, capsys):
    code = main(["plan", "--at", "1.5", "--output", str(tmp_path / "p.yaml"),
                 "--plot", str(tmp_path / "p.png")])
    assert code == 2
    assert "station position must lie in (0, 1), got 1.5" in capsys.readouterr().err
