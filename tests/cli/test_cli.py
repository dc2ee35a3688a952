"""`bifmorph boundary | simulate | identify | paper` vs closed forms, exact maps and the paper.

Each subcommand runs in-process through ``bifmorph_nodes.cli.main``; its
``--json`` output is compared with numbers computed independently here
(Eq. (7) and Eq. (6) in closed form, matrix exponentials, the paper's
values); one run goes through a subprocess for the exit code and the one-line
message.
"""
from __future__ import annotations

import contextlib
import io
import json
import math
import subprocess
import sys

import numpy as np
import pytest
from scipy.linalg import expm

from bifmorph_nodes.cli import main
from bifmorph_nodes.core.models.two_dof import (
    TwoDofModel,
    TwoDofParameters,
    hopf_boundary_a,
    hopf_points,
    pitchfork_boundary_a,
)

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def run_json(capsys, *argv) -> dict:
    assert main([*argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def closed_loop(params: TwoDofParameters, a: float, b: float) -> np.ndarray:
    """``A + B [a b] C`` of Section 2.2, written out from the paper."""
    m1, m2, k1, k2, c1, c2 = (params.m1, params.m2, params.k1, params.k2, params.c1, params.c2)
    return np.array([[0, 0, 1, 0], [0, 0, 0, 1],
                     [-(k1 + k2) / m1, k2 / m1, -(c1 + c2) / m1, c2 / m1],
                     [(a + k2) / m2, (b - k2) / m2, c2 / m2, -c2 / m2]])


# -- boundary ------------------------------------------------------------------------

@pytest.mark.parametrize("k1, k2", [(1.0, 1.0), (0.9, 0.8)])
def test_two_dof_boundary_matches_eq7(capsys, k1, k2):
    out = run_json(capsys, "boundary", "--model", "two-dof", "--k1", str(k1), "--k2", str(k2),
                   "--b-range", "-2", "3", "--points", "6")
    params = TwoDofParameters(k1=k1, k2=k2)
    b = np.array([p["b"] for p in out["points"]])
    np.testing.assert_allclose(b, np.linspace(-2, 3, 6), atol=1e-12)
    np.testing.assert_allclose([p["a"] for p in out["points"]], hopf_boundary_a(b, params),
                               atol=1e-6)
    omega = [next(h.frequency for h in hopf_points(v, params) if h.bounds_stable_region)
             for v in b]
    np.testing.assert_allclose([p["frequency"] for p in out["points"]], omega, rtol=1e-6)
    assert {p["kind"] for p in out["points"]} == {"hopf"}


def test_two_dof_design_point_and_pitchfork(capsys):
    hopf = run_json(capsys, "boundary", "--model", "two-dof", "--b", "1", "--a-start", "-2")
    point = hopf["points"][0]
    assert point["a"] == pytest.approx(-3.0, abs=1e-6)      # Section 3: (a, b) = (-3, 1)
    assert point["frequency"] == pytest.approx(1.0, abs=1e-6)
    eig = np.linalg.eigvals(closed_loop(TwoDofParameters(), point["a"], 1.0))
    assert np.max(eig.real) == pytest.approx(0.0, abs=1e-6)
    fork = run_json(capsys, "boundary", "--model", "two-dof", "--kind", "pitchfork",
                    "--b", "-1", "0", "2")
    np.testing.assert_allclose([p["a"] for p in fork["points"]],
                               pitchfork_boundary_a(np.array([-1.0, 0.0, 2.0])), atol=1e-9)


def test_panel_hopf_point_at_b0_matches_the_paper(capsys):
    out = run_json(capsys, "boundary", "--b", "0")
    point = out["points"][0]
    assert point["a"] == pytest.approx(-468.7, rel=0.005)    # paper, Section 4.2
    assert point["a_lower"] <= point["a"] <= point["a_upper"]
    assert point["frequency"] > 0 and point["status"] == "converged"
    assert out["model"]["sections"] == 80 and out["loop"] == "continuous"


# -- simulate ------------------------------------------------------------------------

def test_simulate_continuous_two_dof_matches_the_matrix_exponential(capsys, tmp_path):
    path = tmp_path / "run.csv"
    a, b, kick, period, duration = -2.5, 0.5, 0.1, 0.005, 8.0
    out = run_json(capsys, "simulate", "--model", "two-dof", "--a", str(a), "--b", str(b),
                   "--kick", str(kick), "--period", str(period), "--duration", str(duration),
                   "--output", str(path))
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    assert data.shape == (out["samples"], 4) and out["samples"] == 1600
    x0 = np.array([kick, 0.0, 0.0, 0.0])
    t = data[-1, 0]
    exact = expm(closed_loop(TwoDofParameters(), a, b) * t) @ x0
    np.testing.assert_allclose(data[-1, 1:3], exact[:2], atol=2e-6)
    np.testing.assert_allclose(data[:, 3], a * data[:, 1] + b * data[:, 2], atol=1e-12)


def test_simulate_sampled_two_dof_matches_the_zero_order_hold(capsys, tmp_path):
    path = tmp_path / "run.npz"
    a, kick, period = -2.0, 0.1, 0.01
    run_json(capsys, "simulate", "--model", "two-dof", "--loop", "sampled", "--a", str(a),
             "--kick", str(kick), "--period", str(period), "--duration", "5",
             "--output", str(path))
    data = np.load(path)
    model = TwoDofModel()
    aug = np.zeros((5, 5))
    aug[:4, :4], aug[:4, 4] = model.state_matrix(), model.input_matrix()
    step = expm(aug * period)
    x = np.array([kick, 0.0, 0.0, 0.0])
    for _ in range(len(data["t"]) - 1):
        x = step[:4, :4] @ x + step[:4, 4] * (a * x[0])
    # trapezoidal step per sample vs the exact hold: O(h^2) per unit time
    assert abs(data["y1"][-1] - x[0]) < 1e-4 * kick
    assert json.loads(str(data["metadata"]))["loop"].startswith("sampled h=0.01")


def test_simulate_reports_the_limit_cycle_frequency(capsys):
    # just past the 2-DOF Hopf point (-3, 1): the cycle turns at omega = 1 (Eq. (7))
    out = run_json(capsys, "simulate", "--model", "two-dof", "--a", "-3.1", "--b", "1",
                   "--beta", "1", "--period", "0.01", "--duration", "100", "--kick", "0.05")
    assert out["frequency"] == pytest.approx(1.0, rel=0.05)
    assert 0 < out["final_amplitude"] < 1 and not out["diverged"]


# -- identify ------------------------------------------------------------------------

def _interval_points(a, b, half_width):
    return [{"a": float(x), "b": float(y), "a_lower": float(x - half_width),
             "a_upper": float(x + half_width)} for x, y in zip(a, b, strict=True)]


def test_identify_two_dof_recovers_the_stiffnesses(capsys, tmp_path):
    b = np.linspace(-2, 4, 9)
    a = hopf_boundary_a(b, TwoDofParameters(k1=0.9, k2=0.8))
    path = tmp_path / "points.json"
    path.write_text(json.dumps({"points": _interval_points(a, b, 0.098)}))
    out = run_json(capsys, "identify", "--model", "two-dof", "--points", str(path))
    assert out["k1"] == pytest.approx(0.9, abs=1e-8)
    assert out["k2"] == pytest.approx(0.8, abs=1e-8)
    assert 0 < out["k1_std"] < 0.1


def test_identify_panel_finds_mid_panel_damage_from_boundary_output(capsys, tmp_path):
    measured = run_json(capsys, "boundary", "--damage", "0.5:0.0125:0.1", "--b", "-2", "0", "2")
    a = [p["a"] for p in measured["points"]]
    path = tmp_path / "points.json"
    path.write_text(json.dumps(_interval_points(a, [-2.0, 0.0, 2.0], 0.4)))
    out = run_json(capsys, "identify", "--points", str(path))
    assert out["damage_detected"] and out["best_location"] == pytest.approx(0.5)
    assert out["best_level"] == pytest.approx(0.1, abs=0.005)


def test_identify_model_less_grades_a_uniform_shift(capsys, tmp_path):
    b = np.linspace(-4, 4, 5)
    healthy = -450.0 - 10.0 * b
    (tmp_path / "base.json").write_text(json.dumps(_interval_points(healthy, b, 0.5)))
    (tmp_path / "meas.json").write_text(json.dumps(_interval_points(0.9 * healthy, b, 0.5)))
    out = run_json(capsys, "identify", "--points", str(tmp_path / "meas.json"),
                   "--baseline", str(tmp_path / "base.json"), "--shift-per-level", "-1")
    assert out["boundary_shift"] == pytest.approx(-0.10, abs=1e-9)
    assert out["best_level"] == pytest.approx(0.10, abs=1e-9) and out["damage_detected"]


#: Healthy sampled-loop boundary at b = -2, 0, 2 for h = 0.001 (the demo's
#: ``predicted_points``, rounded): inputs only, the fit itself is replaced below.
DEMO_POINTS = ((-2.0, -445.49), (0.0, -461.51), (2.0, -478.53))


def _demo_points_file(path, period):
    """points.json as ``bifmorph demo`` writes it: the scheduler's message conversion,
    the session's record of each message, the demo's writer. The points carry what a
    sweep publishes: confidence exactly 1, an unconfirmed point, a ramp point
    (confidence NaN), subcritical false."""
    from bifmorph_nodes.cli.demo import write_points
    from bifmorph_nodes.core.interrogation import MeasuredBoundaryPoint
    from bifmorph_nodes.ros.conversions import measured_point_to_msg
    from bifmorph_nodes.tools.session import message_fields

    kinds = [dict(confidence_level=1.0, confirmed=True, strategy="margin"),
             dict(confidence_level=0.9999, confirmed=False, strategy="margin"),
             dict(confidence_level=math.nan, confirmed=True, strategy="ramp")]
    records = []
    for index, ((b, a), kind) in enumerate(zip(DEMO_POINTS, kinds, strict=True)):
        half = 2.5e-4 * abs(a)    # a sweep's bracket: ~0.05 % of |a| wide
        point = MeasuredBoundaryPoint(a=a, b=b, a_lower=a - half, a_upper=a + half,
                                      frequency=31.7, amplitude=0.06, subcritical=False,
                                      probes=8, sim_time=40.0, **kind)
        records.append(message_fields(measured_point_to_msg(
            point, index=index, scenario="healthy", control_period=period,
            sensor_location=0.5, actuator_location=0.5)))
    write_points(path, records)


class _RecordingIdentifier:
    """Stands in for PanelDamageIdentifier (whose fit has its own tests and costs
    minutes here): keeps what the CLI hands it and answers a fixed estimate."""

    calls: list = []

    def __init__(self, params, loop):
        self.loop = loop

    def identify(self, points):
        from bifmorph_nodes.core.identification import DamageEstimateResult

        self.calls.append((self.loop, tuple(points)))
        return DamageEstimateResult(
            method="model-based", locations=(0.5,), levels=(0.0,), level_std=(0.01,),
            identifiable=(True,), best_location=0.5, best_location_std=0.1, best_level=0.0,
            best_level_std=0.01, identifiable_set=(0.5,), damage_detected=False,
            low_confidence=False, residual=0.0, points_used=len(points), boundary_shift=0.0,
            summary="no damage detected")


def test_identify_takes_every_point_of_the_demo_file(capsys, tmp_path, monkeypatch):
    from bifmorph_nodes.cli import identify

    path = tmp_path / "points.json"
    _demo_points_file(path, 0.001)
    assert "NaN" not in path.read_text()   # strict JSON: the ramp's NaN is null
    monkeypatch.setattr(_RecordingIdentifier, "calls", [])
    monkeypatch.setattr(identify, "PanelDamageIdentifier", _RecordingIdentifier)
    # the README's command (no --period: the points carry their loop)
    out = run_json(capsys, "identify", "--points", str(path))
    ((loop, observations),) = _RecordingIdentifier.calls
    assert loop.sampled and loop.period == 0.001 and out["loop"].startswith("sampled h=0.001")
    assert [o.confirmed for o in observations] == [True, False, True]
    for (b, a), o in zip(DEMO_POINTS, observations, strict=True):  # a 95 % interval each
        assert (o.b, o.a) == (b, a) and o.sigma == pytest.approx(5e-4 * abs(a) / 3.919928)
    assert out["low_confidence"] and "1 unconfirmed boundary points" in out["summary"]
    # the model-less comparison (no model: not replaced) takes the same file
    less = run_json(capsys, "identify", "--points", str(path), "--baseline", str(path))
    assert less["points_used"] == 3 and less["boundary_shift"] == pytest.approx(0, abs=1e-12)
    assert less["low_confidence"] and not less["damage_detected"]


# -- paper ---------------------------------------------------------------------------

@pytest.fixture(scope="module")
def paper_quick(tmp_path_factory):
    stdout = io.StringIO()
    with contextlib.redirect_stdout(stdout):
        code = main(["paper", "--quick", "--json", "--output-dir",
                     str(tmp_path_factory.mktemp("paper"))])
    assert code == 0
    return json.loads(stdout.getvalue())


def test_paper_table_against_the_paper(paper_quick):
    rows = {r["key"]: r["value"] for r in paper_quick["rows"]}
    assert rows["healthy_hopf_a"] == pytest.approx(-468.7, rel=0.005)
    assert 9.0 < rows["mid10_shift"] < 11.0                  # paper: 9.7 %
    assert rows["quarter10_shift"] < 1.0                     # paper: not distinguishable
    assert abs(rows["modal_shift"] - 0.15) < 0.05            # paper: 0.15 %
    assert rows["two_dof_hopf_a"] == pytest.approx(-3.0, abs=1e-9)
    assert rows["sampled_hopf_a"] == pytest.approx(rows["healthy_hopf_a"], rel=0.005)
    mc = paper_quick["monte_carlo"]
    assert mc["sets"] == 10000
    np.testing.assert_allclose(mc["mean"], [0.8971, 0.8972], atol=0.005)   # paper
    np.testing.assert_allclose(mc["std"], [0.0293, 0.0331], rtol=0.1)      # paper
    np.testing.assert_allclose(mc["efficiency"], 1.0, atol=0.05)


def test_paper_writes_every_figure(paper_quick):
    figures = paper_quick["figures"]
    assert set(figures) == {"fig3", "fig4", "fig5", "fig8", "fig13", "fig14", "fig15", "fig16"}
    for path in figures.values():
        with open(path, "rb") as handle:
            head = handle.read(8)
            assert head == PNG_SIGNATURE and len(head + handle.read()) > 10_000


def test_paper_figures_15_and_16_show_the_cycles_the_text_describes(paper_quick):
    cycles = paper_quick["limit_cycles"]
    assert set(cycles) == {"healthy", "quarter10", "mid10", "both10"}
    rows = {r["key"]: r["value"] for r in paper_quick["rows"]}
    healthy = cycles["healthy"]
    assert healthy["b"] == [-8.0, -4.0, 0.0, 4.0, 8.0]
    # the saturated design: |f| <= 30 at |a| ~ 470 bounds |w| near 30 / 470 (criticality)
    assert all(0.05 < amplitude < 0.08 for amplitude in healthy["amplitude"])
    # each point is 1 % past its own curve's Hopf point (Fig. 14's curves)
    curve = paper_quick["panel_curves"]["mid10"]
    for b, a in zip(cycles["mid10"]["b"], cycles["mid10"]["a"], strict=True):
        assert a == pytest.approx(np.interp(b, curve["b"], curve["a"]), rel=1e-6)
    # 10 % at x = 1/2 moves a by ~10 %; the saturated force then holds a cycle ~10 % larger,
    # and x = 1/4 (off the node) changes it by well under 1 % (issue 15: ~0.3 %)
    assert 8.0 < rows["mid10_amplitude_change"] < 13.0
    assert 0.0 < rows["quarter10_amplitude_change"] < 1.0
    # Fig. 16: one closed cycle per scenario, w up to the amplitude, dw/dtau ~ omega w
    for name, record in cycles.items():
        w, dw = np.array(record["portrait"]["w"]), np.array(record["portrait"]["dw"])
        amplitude = record["amplitude"][record["b"].index(0.0)]
        assert np.abs(w).max() == pytest.approx(amplitude, rel=2e-3), name
        assert 25.0 < np.abs(dw).max() / amplitude < 45.0, name   # omega ~ 32
        # closed: one period of the cycle's own, to a step (omega dt = 0.064)
        assert np.hypot(w[-1] - w[0], (dw[-1] - dw[0]) / 32.0) < 0.05 * amplitude, name


# -- bad input -----------------------------------------------------------------------

@pytest.mark.parametrize("argv, needle", [
    (["boundary", "--b", "0", "--damage", "0.5:0.0125:1.2"], "--damage"),
    (["boundary", "--b", "3", "1"], "--b must be strictly increasing"),
    (["boundary", "--model", "two-dof", "--b", "0", "--sections", "40"], "--sections"),
    (["boundary", "--b", "0", "--loop", "sampled", "--period", "-1"], "--period"),
    (["boundary", "--b-range", "0", "1", "--points", "1"], "--points"),
    (["simulate", "--a", "-1", "--output", "run.txt"], "--output"),
    (["simulate", "--a", "-1", "--duration", "0"], "--duration"),
    (["identify", "--points", "/nonexistent/points.json"], "--points"),
])
def test_bad_input_exits_2_naming_the_argument(capsys, argv, needle):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1


def test_unknown_model_is_an_argparse_error(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["boundary", "--model", "beam", "--b", "0"])
    assert exit_info.value.code == 2 and "--model" in capsys.readouterr().err


def test_subprocess_exit_code_and_one_line_message():
    result = subprocess.run(
        [sys.executable, "-c", "import sys; from bifmorph_nodes.cli import main; "
         "sys.exit(main())", "boundary", "--b", "0", "--sensor-location", "1.5"],
        capture_output=True, text=True, timeout=60)
    assert result.returncode == 2 and result.stdout == ""
    assert result.stderr.strip() == ("bifmorph boundary: error: --sensor-location: x_s "
                                     "(sensor_location) must lie in (0, 1), got 1.5")


def test_a_reader_that_leaves_early_ends_the_command_quietly(tmp_path):
    # `bifmorph plan ... | head -1`: the pipe closes before the table is printed
    command = [sys.executable, "-c", "import sys; from bifmorph_nodes.cli import main; "
               "sys.exit(main())", "plan", "--at", "0.25", "0.5", "--budget", "2",
               "--b-grid", "0", "--sections", "20", "--output", str(tmp_path / "plan.yaml"),
               "--plot", str(tmp_path / "plan.png")]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    process.stdout.close()  # before the interpreter is even up
    _, stderr = process.communicate(timeout=120)
    # (not an empty stderr: a fresh machine's matplotlib says it builds its font cache)
    assert process.returncode == 141, stderr.decode()
    assert b"Traceback" not in stderr and b"BrokenPipe" not in stderr, stderr.decode()
    assert (tmp_path / "plan.yaml").exists()  # the work before the output is done
