"""``bifmorph paper``: this implementation's numbers beside the paper's, and its figures.

Panel (Section 4.2, m = 80, lambda = 100, R_x = -pi^2, nu = 0.252, mu/M =
0.01, x_s = x_a = 1/2, damage over one section = 1.25 % of the length): the
healthy Hopf point at b = 0, the relative shifts of that point for 10 % and
20 % loss at x = 1/2, 10 % at x = 1/4 and both, the shift of the first
in-vacuo modal frequency, and the point of the sampled loop at the default
h. 2-DOF (Section 2.2): the (a, b) = (-3, 1) Hopf point and the Monte Carlo
reconstruction of k1 = k2 = 0.9 from 10,000 noisy sets, beside its
Cramer-Rao bound. The limit cycle 1 % of |a| past the continuous Hopf points
(the sweep's confirmation offset) under the default nonlinear design: its
amplitude along the boundary (Fig. 15) and its phase portrait at b = 0
(Fig. 16), healthy and damaged. Writes Figs. 3, 4, 5, 8, 13, 14, 15 and 16 as
PNG files.
"""
from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from ..core.analysis.boundary import hopf_point
from ..core.analysis.continuation import continue_boundary
from ..core.analysis.limit_cycle import cycle_past
from ..core.analysis.stability import SampledLoop
from ..core.identification import PAPER_SIGMA_A, PAPER_TRUE_K, monte_carlo_two_dof
from ..core.models.panel import PanelModel, PanelParameters, section_damage
from ..core.models.two_dof import TwoDofParameters, hopf_a_and_sensitivity, hopf_boundary_a
from ..core.validation import ConvergenceError, ParameterError
from ._common import DEFAULT_PERIOD, add_json_argument, dump_json, format_table

#: Panel scenarios: name -> (label, ((location, level), ...)); one section each.
PANEL_SCENARIOS = {
    "healthy": ("healthy", ()),
    "mid10": ("10 % at $x = 1/2$", ((0.5, 0.10),)),
    "mid20": ("20 % at $x = 1/2$", ((0.5, 0.20),)),
    "quarter10": ("10 % at $x = 1/4$", ((0.25, 0.10),)),
    "both10": ("10 % at $x = 1/4$ and $1/2$", ((0.25, 0.10), (0.5, 0.10))),
}
#: Scenarios of Figs. 13 (levels at x = 1/2) and 14 (locations).
FIGURE_13 = ("healthy", "mid10", "mid20")
FIGURE_14 = ("healthy", "quarter10", "mid10", "both10")
#: Scenarios of Figs. 15 and 16: those of Fig. 14, as in the paper.
FIGURE_15 = FIGURE_14
#: Fig. 15 simulates the cycle at the boundary points whose b is a multiple of
#: this (full: 11 of the 41 b values; --quick: 5 of the 11); b = 0 is Fig. 16's.
CYCLE_B_STEP = 2.0
QUICK_CYCLE_B_STEP = 4.0
#: b range of the panel figures: the first-instability Hopf curve is smooth here
#: (it turns back near b = 17).
PANEL_B_RANGE = (-10.0, 10.0)
#: b values solved per panel curve (full, --quick).
PANEL_CURVE_POINTS = 41
QUICK_CURVE_POINTS = 11
#: Monte Carlo sets (the paper's 10,000) and the seed used for them.
MONTE_CARLO_SETS = 10000
MONTE_CARLO_SEED = 0
#: The paper's numbers (Sections 2.2, 3 and 4.2).
PAPER_HEALTHY_A = -468.7
PAPER_MID10_SHIFT = 9.7
PAPER_MODAL_SHIFT = 0.15
PAPER_MC_MEAN = (0.8971, 0.8972)
PAPER_MC_STD = (0.0293, 0.0331)
PAPER_TWO_DOF_POINT = (-3.0, 1.0)
#: Figure files written into --output-dir.
FIGURE_FILES = {"fig3": "fig03_two_dof_loci.png", "fig4": "fig04_k1_damage.png",
                "fig5": "fig05_k1_k2_damage.png", "fig8": "fig08_noisy_points.png",
                "fig13": "fig13_panel_damage_levels.png",
                "fig14": "fig14_panel_damage_locations.png",
                "fig15": "fig15_cycle_amplitude.png", "fig16": "fig16_phase_portraits.png"}


def register(subparsers) -> None:
    parser = subparsers.add_parser("paper", help="reproduce the paper's numbers and figures",
                                   description=__doc__.split("\n\n")[0])
    parser.add_argument("--output-dir", type=Path, default=Path("paper_figures"),
                        metavar="DIR", help="where the PNG figures go (default %(default)s)")
    parser.add_argument("--quick", action="store_true",
                        help=f"coarser panel curves ({QUICK_CURVE_POINTS} instead of "
                             f"{PANEL_CURVE_POINTS} b values each)")
    add_json_argument(parser)
    parser.set_defaults(func=run)


def panel_plant(name: str) -> PanelModel:
    regions = tuple(section_damage(x, level) for x, level in PANEL_SCENARIOS[name][1])
    return PanelModel(PanelParameters(damage=regions))


def relative_change(value: float, reference: float) -> float:
    """``|value - reference| / |reference|`` in % (the paper's "relative difference")."""
    return 100.0 * abs(value - reference) / abs(reference)


def _row(key, quantity, value, paper, note=""):
    return {"key": key, "quantity": quantity, "value": value, "paper": paper, "note": note}


def panel_results(curve_points: int) -> tuple[list[dict], dict, dict]:
    """Table rows of the panel, the boundary curves ``name -> (a, b)`` and their points."""
    plants = {name: panel_plant(name) for name in PANEL_SCENARIOS}
    points = {name: hopf_point(plant, 0.0) for name, plant in plants.items()}
    healthy = points["healthy"]
    sampled = hopf_point(plants["healthy"], 0.0, SampledLoop(DEFAULT_PERIOD))
    omega_h = plants["healthy"].vacuum_modal_frequencies(1)[0]
    omega_d = plants["mid10"].vacuum_modal_frequencies(1)[0]
    shift = {name: relative_change(points[name].a, healthy.a) for name in PANEL_SCENARIOS}
    rows = [
        _row("healthy_hopf_a", "panel: healthy Hopf a at b = 0 (continuous loop)", healthy.a,
             PAPER_HEALTHY_A, f"{relative_change(healthy.a, PAPER_HEALTHY_A):.2f} % from the "
             "paper"),
        _row("healthy_hopf_frequency", "panel: flutter frequency there (rad/tau)",
             healthy.frequency, None),
        _row("mid10_shift", "panel: |da|/|a| at b = 0, 10 % loss at x = 1/2 (%)",
             shift["mid10"], PAPER_MID10_SHIFT, f"a = {points['mid10'].a:.2f}"),
        _row("mid20_shift", "panel: |da|/|a| at b = 0, 20 % loss at x = 1/2 (%)",
             shift["mid20"], None, "paper: moves proportionally to the level"),
        _row("quarter10_shift", "panel: |da|/|a| at b = 0, 10 % loss at x = 1/4 (%)",
             shift["quarter10"], None, "paper: not distinguishable from healthy"),
        _row("both10_shift", "panel: |da|/|a| at b = 0, 10 % at x = 1/4 and 1/2 (%)",
             shift["both10"], None, "paper: not distinguishable from x = 1/2 alone"),
        _row("modal_shift", "panel: first in-vacuo modal frequency, 10 % at x = 1/2 (%)",
             relative_change(omega_d, omega_h), PAPER_MODAL_SHIFT,
             f"omega_1 = {omega_h:.4f} -> {omega_d:.4f}"),
        _row("sampled_hopf_a", f"panel: healthy Hopf a at b = 0, sampled loop h = "
             f"{DEFAULT_PERIOD:g} (ZOH)", sampled.a, None,
             f"{relative_change(sampled.a, healthy.a):.2f} % from the continuous loop"),
    ]
    b_values = np.linspace(*PANEL_B_RANGE, curve_points)
    curves, boundary_points = {}, {}
    for name in dict.fromkeys(FIGURE_13 + FIGURE_14):
        curve = continue_boundary(plants[name], b_values=b_values)
        curves[name] = (np.array([p.a for p in curve]), np.array([p.b for p in curve]))
        boundary_points[name] = curve
    return rows, curves, boundary_points


def cycle_results(boundary_points: dict, b_step: float) -> dict:
    """The limit cycle past the Hopf points of Figs. 15 and 16 (default nonlinear design).

    Returns
    -------
    dict
        ``name -> {"b", "a", "amplitude", "frequency": lists over the points
        whose b is a multiple of b_step, "portrait": {"w", "dw"} at b = 0}``;
        a point without a settled cycle has NaN amplitude and frequency.
    """
    out = {}
    for name in FIGURE_15:
        plant = panel_plant(name)
        record = {"b": [], "a": [], "amplitude": [], "frequency": [], "portrait": None}
        for point in boundary_points[name]:
            if abs(point.b / b_step - round(point.b / b_step)) > 1e-9:
                continue
            try:
                cycle = cycle_past(plant, point)
                amplitude, frequency = ((cycle.amplitude, cycle.frequency) if cycle.settled
                                        else (math.nan, math.nan))
            except ConvergenceError:
                amplitude = frequency = math.nan
                cycle = None
            for key, value in (("b", point.b), ("a", point.a), ("amplitude", amplitude),
                               ("frequency", frequency)):
                record[key].append(value)
            if point.b == 0.0 and cycle is not None:
                record["portrait"] = {"w": cycle.displacement.tolist(),
                                      "dw": cycle.velocity.tolist()}
        out[name] = record
    return out


def cycle_rows(cycles: dict) -> list[dict]:
    """Table rows of the cycles at b = 0: the healthy amplitude and frequency, the changes."""
    at_zero = {name: dict(zip(("amplitude", "frequency"), next(
        ((amp, freq) for b, amp, freq in zip(c["b"], c["amplitude"], c["frequency"],
                                             strict=True) if b == 0.0),
        (math.nan, math.nan)), strict=True)) for name, c in cycles.items()}
    healthy = at_zero["healthy"]
    rows = [_row("healthy_cycle_amplitude", "panel: limit-cycle amplitude max|w(1/2)|, b = 0, "
                 "1 % past the point (default design)", healthy["amplitude"], None,
                 "saturation |f| <= 30 bounds it"),
            _row("healthy_cycle_frequency", "panel: limit-cycle frequency there (rad/tau)",
                 healthy["frequency"], None, "above the onset's: the stretching stiffens")]
    for name in FIGURE_15[1:]:
        rows.append(_row(f"{name}_amplitude_change", f"panel: amplitude change at b = 0, "
                         f"{PANEL_SCENARIOS[name][0].replace('$', '')} (%)",
                         100.0 * (at_zero[name]["amplitude"] / healthy["amplitude"] - 1.0),
                         None, "paper: changes dramatically"))
    return rows


def two_dof_results() -> tuple[list[dict], dict, dict]:
    """Table rows of the 2-DOF system, the Monte Carlo record and Fig. 8's noisy points."""
    a_point = float(hopf_boundary_a(PAPER_TWO_DOF_POINT[1]))
    mc = monte_carlo_two_dof(sets=MONTE_CARLO_SETS, seed=MONTE_CARLO_SEED)
    # the same noisy sets as the Monte Carlo (same seed, design and draw order)
    b = np.array(mc.b_values)
    a_true, _, _ = hopf_a_and_sensitivity(b, *mc.true_k)
    rng = np.random.default_rng(mc.seed)
    noisy = a_true[None, :] + mc.sigma_a * rng.standard_normal((mc.sets, b.size))
    rows = [_row("two_dof_hopf_a", "2-DOF: Hopf a at b = 1 (Eq. (7))", a_point,
                 PAPER_TWO_DOF_POINT[0], "the design point of Section 3")]
    for i, name in enumerate(("k1", "k2")):
        rows.append(_row(f"mc_mean_{name}", f"2-DOF Monte Carlo: mean {name} "
                         f"({mc.sets} sets, sigma_a = {mc.sigma_a:g})", mc.mean[i],
                         PAPER_MC_MEAN[i], f"true {mc.true_k[i]:g}"))
    for i, name in enumerate(("k1", "k2")):
        rows.append(_row(f"mc_std_{name}", f"2-DOF Monte Carlo: std {name}", mc.std[i],
                         PAPER_MC_STD[i], f"Cramer-Rao bound {mc.crb[i]:.4f}, efficiency "
                         f"{mc.efficiency[i]:.3f}"))
    record = {"true_k": mc.true_k, "b_values": mc.b_values, "sigma_a": mc.sigma_a,
              "sets": mc.sets, "seed": mc.seed, "mean": mc.mean, "std": mc.std,
              "crb": mc.crb, "efficiency": mc.efficiency, "failures": mc.failures}
    points = {"b": b, "a_mean": noisy.mean(axis=0), "a_std": noisy.std(axis=0, ddof=1)}
    return rows, record, points


def write_figures(output_dir: Path, curves: dict, noisy_points: dict,
                  cycles: dict) -> dict[str, str]:
    """Figs. 3, 4, 5, 8, 13-16 into ``output_dir``; returns ``key -> path``."""
    from ..views import figures

    out = {key: output_dir / name for key, name in FIGURE_FILES.items()}
    figures.figure_3(out["fig3"])
    figures.figure_4(out["fig4"])
    figures.figure_5(out["fig5"])
    figures.figure_8(out["fig8"], noisy_points["b"], noisy_points["a_mean"],
                     noisy_points["a_std"], TwoDofParameters(k1=PAPER_TRUE_K[0],
                                                             k2=PAPER_TRUE_K[1]))
    figures.figure_13(out["fig13"], [(n, PANEL_SCENARIOS[n][0], *curves[n]) for n in FIGURE_13])
    figures.figure_14(out["fig14"], [(n, PANEL_SCENARIOS[n][0], *curves[n]) for n in FIGURE_14])
    labelled = [(n, PANEL_SCENARIOS[n][0], cycles[n]) for n in FIGURE_15]
    figures.figure_15(out["fig15"], [(n, label, c["b"], c["amplitude"])
                                     for n, label, c in labelled])
    figures.figure_16(out["fig16"], [(n, label, c["portrait"]["w"], c["portrait"]["dw"])
                                     for n, label, c in labelled if c["portrait"]])
    return {key: str(path) for key, path in out.items()}


def reproduce(output_dir: Path, *, quick: bool = False) -> dict:
    """Everything ``bifmorph paper`` reports, as a JSON-ready dict."""
    start = time.perf_counter()
    panel_rows, curves, boundary_points = panel_results(
        QUICK_CURVE_POINTS if quick else PANEL_CURVE_POINTS)
    cycles = cycle_results(boundary_points, QUICK_CYCLE_B_STEP if quick else CYCLE_B_STEP)
    two_dof_rows, monte_carlo, noisy_points = two_dof_results()
    try:
        figure_paths = write_figures(output_dir, curves, noisy_points, cycles)
    except OSError as error:
        raise ParameterError(f"--output-dir {str(output_dir)!r}: {error}") from None
    return {"rows": panel_rows + cycle_rows(cycles) + two_dof_rows, "monte_carlo": monte_carlo,
            "sigma_a": PAPER_SIGMA_A, "figures": figure_paths,
            "panel_curves": {n: {"a": a.tolist(), "b": b.tolist()} for n, (a, b) in
                             curves.items()},
            "limit_cycles": cycles,
            "quick": quick, "elapsed_s": time.perf_counter() - start}


def _fmt(value) -> str:
    if value is None:
        return "-"
    if isinstance(value, float) and not math.isfinite(value):
        return "nan"
    return f"{value:.6g}" if isinstance(value, float) else str(value)


def run(args) -> int:
    result = reproduce(args.output_dir, quick=args.quick)
    if args.json:
        print(dump_json(result))
        return 0
    rows = [[r["quantity"], _fmt(r["value"]), _fmt(r["paper"]), r["note"]]
            for r in result["rows"]]
    print(format_table(["quantity", "this implementation", "paper", "note"], rows))
    print("\nFigures:")
    for path in result["figures"].values():
        print(f"  {path}")
    print(f"({result['elapsed_s']:.1f} s)")
    return 0
