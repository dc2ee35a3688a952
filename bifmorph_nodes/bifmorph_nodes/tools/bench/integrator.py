"""Speed and accuracy of the trapezoidal integrator against scipy's BDF and Radau.

Run ``python -m bifmorph_nodes.tools.bench.integrator [--quick] [--json]``.

The problem is the m = 80 panel in the continuous closed loop ``f = a w(1/2)``
with ``a = -480`` (12 past the Hopf point, supercritical: a limit cycle of
amplitude ~0.054 at x = 1/2, NOTES.md). What matters is that cycle's
amplitude and frequency. Every solver is first scored on one period of the
settled cycle (all start from the same state just before an upward zero
crossing of ``w(1/2)``) against a converged reference (the trapezoid at a
tiny step, its own error estimated from the step halved): this fixes each
solver's matched-accuracy setting, the largest trapezoid step and the
loosest ``rtol`` that keep both within 0.1 %. ``solve_ivp`` gets the analytic
sparse Jacobian (exact but for the dense rank-one stretching term, which only
slows its Newton iterations; ``jac_sparsity`` with finite differences cost
the same here).

The speed-up at matched accuracy is then reported in two regimes, because
the adaptive solvers' cost per time unit depends on them by two orders of
magnitude while the fixed-step cost does not:

- right after a kick (the first ``KICK_WINDOW`` time units from a first-mode
  shape, which leaves the stiff finite-difference modes ringing, as every
  gain switch and every kick of an interrogation does): the regime of the
  issue's 29 s (BDF) and 108 s (Radau) per time unit;
- on the settled cycle, where the stiff modes have decayed and Radau's
  error control lets it take large steps. The issue's premise (error control
  resolving the stiff modes) does not hold there, so the 300x goal is judged
  after the kick; the settled-cycle ratios are reported beside it.

All times are process CPU times (the machine is shared and noisy), medians
over repeats with the interquartile range.
"""
from __future__ import annotations

import math
import time
from functools import partial

import numpy as np
import scipy.sparse as sp
from scipy.integrate import solve_ivp

from ...core.loop.feedback import FeedbackLaw
from ...core.loop.integrator import ClosedLoopIntegrator, HeldForceIntegrator
from ...core.models.panel import PanelModel, PanelParameters
from .report import bench_main

#: Sections of the cost-scaling rows (the paper's m = 80 and two octaves around).
SECTIONS = (40, 80, 160, 320)
#: Step of the fast integrator: the plant node's control period (DESIGN.md).
STEP = 0.0005
#: Steps at which the accuracy of the fast integrator is shown (the largest one
#: meeting :data:`ACCURACY_GOAL` is its matched-accuracy setting).
ACCURACY_STEPS = (0.0005, 0.001, 0.002, 0.003, 0.004)
#: The benchmark loop: supercritical linear feedback with a clear limit cycle (NOTES.md).
LAW = FeedbackLaw(a=-480.0)
#: Amplitude of the first-mode kick the settling run starts from (near the cycle).
KICK = 0.054
#: Relative accuracy asked of amplitude and frequency (the issue's 0.1 %).
ACCURACY_GOAL = 1e-3
#: Speed-up asked per simulated time unit (issue 3).
SPEED_GOAL = 300.0
#: Cost per step asked at m = 80 (issue 3), in microseconds.
STEP_COST_GOAL = 30.0
#: Time units after the kick over which the adaptive solvers are timed (the
#: ringing stiff modes decay over ~1; the quick run times the first 0.1).
KICK_WINDOW = 2.0
#: ``rtol`` values tried for each adaptive solver, loosest first (``atol = 1e-3 rtol``).
IVP_RTOLS = {"BDF": (1e-2, 1e-3, 1e-4), "Radau": (1e-2, 1e-3, 1e-4)}


def cycle_features(times: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """``(amplitude, angular frequency)`` over the last full period of a sampled signal.

    The period runs between the last two upward zero crossings (linear
    interpolation); the amplitude is half the peak-to-peak value inside it,
    each extremum refined by a parabola through its three samples.
    """
    up = np.flatnonzero((y[:-1] < 0) & (y[1:] >= 0))
    if up.size < 2:
        raise ValueError("the window holds less than one full period")
    up = up[-2:]
    crossings = times[up] - y[up] * (times[up + 1] - times[up]) / (y[up + 1] - y[up])
    inside = slice(up[0] + 1, up[1] + 1)
    extrema = []
    for index in (int(np.argmax(y[inside])), int(np.argmin(y[inside]))):
        k = up[0] + 1 + index
        left, mid, right = y[k - 1], y[k], y[k + 1]
        curvature = left - 2 * mid + right
        extrema.append(mid - 0.125 * (left - right) ** 2 / curvature if curvature else mid)
    return 0.5 * (extrema[0] - extrema[1]), 2 * math.pi / (crossings[1] - crossings[0])


def settled_cycle_state(plant: PanelModel, law: FeedbackLaw, settle_time: float) -> np.ndarray:
    """The state just before an upward crossing of ``y1`` after settling from a kick."""
    solver = ClosedLoopIntegrator(plant, law, STEP, plant.first_mode_state(KICK))
    solver.advance(int(round(settle_time / STEP)))
    while True:
        before, state = solver.outputs()[0], solver.y
        solver.step()
        if before < 0 <= solver.outputs()[0]:
            return state


def _trapezoid_window(plant, law, state, step, window, newton_tol=None):
    kwargs = {} if newton_tol is None else {"newton_tol": newton_tol}
    solver = ClosedLoopIntegrator(plant, law, step, state, **kwargs)
    steps = int(math.ceil(window / step))
    y = np.empty(steps + 1)
    y[0] = solver.outputs()[0]
    for k in range(steps):
        solver.step()
        y[k + 1] = solver.outputs()[0]
    return cycle_features(step * np.arange(steps + 1), y)


def _closed_loop_jacobian(plant, law):
    """``(rhs, jac)`` of the first-order closed loop for ``solve_ivp`` (linear law)."""
    n = plant.dof
    outputs = plant.output_matrix_state()
    feedback = sp.csr_matrix(np.outer(plant.input_matrix(), law.gain_row @ outputs))
    top = sp.hstack([sp.csr_matrix((n, n)), sp.eye(n)])
    stiffness, damping = plant.stiffness_operator, plant.damping_operator

    def rhs(t, x):
        return plant.rhs(x, law.force(*(outputs @ x))[0])

    def jac(t, x):
        banded = plant.nonlinear_jacobian(x[:n])[0]
        return (sp.vstack([top, sp.hstack([stiffness + banded, damping])]) + feedback).tocsc()

    return rhs, jac


def _ivp_window(plant, law, state, method, rtol, window, *, features=True):
    """``solve_ivp`` over ``window``: ``(features or None, CPU seconds, result)``."""
    rhs, jac = _closed_loop_jacobian(plant, law)
    times = np.arange(0.0, window, 1e-4) if features else None
    start = time.process_time()
    result = solve_ivp(rhs, (0.0, window), state, method=method, jac=jac, rtol=rtol,
                       atol=1e-3 * rtol, t_eval=times)
    cpu = time.process_time() - start
    if not result.success:
        raise RuntimeError(f"{method} failed: {result.message}")
    found = cycle_features(result.t, plant.output_matrix[0] @ result.y[: plant.dof]) \
        if features else None
    return found, cpu, result


def _time_steps(solver_factory, steps: int, repeats: int, *, held: bool) -> list[float]:
    """Microseconds per step, one value per repeat (held: one ``set_force`` per step)."""
    solver = solver_factory()
    solver.advance(200)  # warm up: caches, Newton history
    costs = []
    for _ in range(repeats):
        start = time.process_time()
        if held:
            for k in range(steps):
                solver.set_force(0.01 if k & 1 else -0.01)
                solver.advance(1)
        else:
            solver.advance(steps)
        costs.append((time.process_time() - start) / steps * 1e6)
    if solver.status == "failed":
        raise RuntimeError(solver.message)
    return costs


def _time_after_kick(plant, step: float, window: float, repeats: int) -> list[float]:
    """Microseconds per step over the first ``window`` after a kick, from ``reset`` on.

    The window the adaptive solvers are timed on, so that the two sides of the
    after-kick ratio cover the same simulated time. The solver is built once
    (its banded LU depends on the plant and the step only, as in the plant
    node, which resets it at every new run); its construction is timed apart
    (:func:`_construction_ms`).
    """
    steps = int(math.ceil(window / step))
    state = plant.first_mode_state(KICK)
    solver = ClosedLoopIntegrator(plant, LAW, step, state)
    costs = []
    for _ in range(repeats):
        start = time.process_time()
        solver.reset(state)
        message = solver.advance(steps)
        costs.append((time.process_time() - start) / steps * 1e6)
        if message is not None:
            raise RuntimeError(message)
    return costs


def _construction_ms(plant, step: float, repeats: int) -> dict:
    """CPU milliseconds to build a closed-loop solver (operators, band storage, LU)."""
    state = plant.first_mode_state(KICK)
    costs = []
    for _ in range(repeats):
        start = time.process_time()
        ClosedLoopIntegrator(plant, LAW, step, state)
        costs.append((time.process_time() - start) * 1e3)
    return _summary(costs)


def _summary(values) -> dict:
    q1, median, q3 = np.percentile(values, [25, 50, 75])
    return {"median": float(median), "iqr": float(q3 - q1), "repeats": len(values)}


def run(quick: bool = False) -> dict:
    """Measure speed and accuracy; returns rows and the derived ratios.

    Parameters
    ----------
    quick : bool
        Fewer repeats, shorter windows and one ``rtol`` per adaptive solver
        (< 30 s); the full run takes one to two minutes.

    Returns
    -------
    dict
        ``step_rows`` (cost per step against m, closed loop and held force),
        ``scaling`` (log-log slope and linear fit of cost against m),
        ``reference`` (converged amplitude and frequency with their estimated
        errors), ``accuracy_rows`` (the fast integrator at several steps),
        ``ivp_rows`` (BDF and Radau on the cycle: rtol, accuracy, cost per
        time unit), ``transient_rows`` (their cost per time unit right after a
        kick, at the rtol matched on the cycle), ``ratios`` and ``goals``.
    """
    repeats, steps = (3, 500) if quick else (7, 2000)
    # the window starts just before an upward crossing: 1.2 periods hold a full one
    settle_time, window = (5.0, 0.24) if quick else (30.0, 2.0)
    transient_window = 0.1 if quick else KICK_WINDOW
    step_rows = []
    for m in SECTIONS:
        plant = PanelModel(PanelParameters(sections=m))
        kick = plant.first_mode_state(KICK)
        for mode, factory in (
                ("closed loop", partial(ClosedLoopIntegrator, plant, LAW, STEP, kick)),
                ("held force", partial(HeldForceIntegrator, plant, STEP, kick))):
            costs = _summary(_time_steps(factory, steps, repeats, held=mode == "held force"))
            step_rows.append({"mode": mode, "m": m, "step": STEP, "us_per_step": costs,
                              "s_per_time_unit": costs["median"] * 1e-6 / STEP})
    scaling = {}
    for mode in ("closed loop", "held force"):
        ms = np.array([r["m"] for r in step_rows if r["mode"] == mode], dtype=float)
        us = np.array([r["us_per_step"]["median"] for r in step_rows if r["mode"] == mode])
        slope = float(np.polyfit(np.log(ms), np.log(us), 1)[0])
        per_section, overhead = np.polyfit(ms, us, 1)
        scaling[mode] = {"loglog_slope": slope, "overhead_us": float(overhead),
                         "us_per_section": float(per_section)}

    # every solver starts on the settled cycle and is scored on the window's last period
    plant = PanelModel()
    state = settled_cycle_state(plant, LAW, settle_time)
    fine_step = 2e-5
    fine = _trapezoid_window(plant, LAW, state, fine_step, window, newton_tol=1e-12)
    coarse = _trapezoid_window(plant, LAW, state, 2 * fine_step, window, newton_tol=1e-12)
    # second order: the fine run's error is ~(coarse - fine) / 3; extrapolate it away
    amplitude, frequency = ((4 * f - c) / 3 for f, c in zip(fine, coarse, strict=True))
    reference = {"amplitude": amplitude, "frequency": frequency,
                 "amplitude_error_estimate": abs(fine[0] - coarse[0]) / 3 / amplitude,
                 "frequency_error_estimate": abs(fine[1] - coarse[1]) / 3 / frequency,
                 "step": fine_step, "window": window, "settle_time": settle_time}

    def scored(features):
        row = {"amplitude_error": features[0] / amplitude - 1,
               "frequency_error": features[1] / frequency - 1}
        row["meets_accuracy"] = bool(max(abs(row["amplitude_error"]),
                                         abs(row["frequency_error"])) <= ACCURACY_GOAL)
        return row

    accuracy_rows = []
    for h in ACCURACY_STEPS:
        cost = _summary(_time_steps(partial(ClosedLoopIntegrator, plant, LAW, h, state),
                                    steps, repeats, held=False))
        accuracy_rows.append({"step": h, **scored(_trapezoid_window(plant, LAW, state, h, window)),
                              "us_per_step": cost, "s_per_time_unit": cost["median"] * 1e-6 / h})

    ivp_rows, transient_rows = [], []
    for method, rtols in IVP_RTOLS.items():
        for rtol in rtols[:1] if quick else rtols:
            features, cpu, result = _ivp_window(plant, LAW, state, method, rtol, window)
            ivp_rows.append({"method": method, "rtol": rtol, **scored(features),
                             "s_per_time_unit": cpu / window, "window": window,
                             "nfev": result.nfev, "njev": result.njev, "nlu": result.nlu})
            if ivp_rows[-1]["meets_accuracy"]:
                break
        _, cpu, result = _ivp_window(plant, LAW, plant.first_mode_state(KICK), method,
                                     ivp_rows[-1]["rtol"], transient_window, features=False)
        transient_rows.append({"method": method, "rtol": ivp_rows[-1]["rtol"],
                               "window": transient_window, "steps": result.t.size - 1,
                               "s_per_time_unit": cpu / transient_window})

    fast = next(r for r in accuracy_rows if r["step"] == STEP)
    matched = max((r for r in accuracy_rows if r["meets_accuracy"]),
                  key=lambda r: r["step"], default=fast)
    kicked = _summary(_time_after_kick(plant, matched["step"], transient_window, repeats))
    after_kick = {"us_per_step": kicked,
                  "s_per_time_unit": kicked["median"] * 1e-6 / matched["step"],
                  "construction_ms": _construction_ms(plant, matched["step"], repeats)}
    ratios = {}
    for method in IVP_RTOLS:
        cycle = [r for r in ivp_rows if r["method"] == method][-1]
        transient = next(r for r in transient_rows if r["method"] == method)
        ratios[method] = {
            "rtol": cycle["rtol"], "matched": cycle["meets_accuracy"],
            "matched_step": matched["step"],
            "on_cycle": cycle["s_per_time_unit"] / matched["s_per_time_unit"],
            "after_kick": transient["s_per_time_unit"] / after_kick["s_per_time_unit"],
            "on_cycle_at_node_step": cycle["s_per_time_unit"] / fast["s_per_time_unit"]}
    held80 = next(r for r in step_rows if r["mode"] == "held force" and r["m"] == 80)
    closed80 = next(r for r in step_rows if r["mode"] == "closed loop" and r["m"] == 80)
    goals = {
        "speed_300x_after_kick": all(r["after_kick"] >= SPEED_GOAL and r["matched"]
                                     for r in ratios.values()),
        "step_cost_30us_m80_held": held80["us_per_step"]["median"] <= STEP_COST_GOAL,
        "step_cost_30us_m80_closed_loop": closed80["us_per_step"]["median"] <= STEP_COST_GOAL,
        "accuracy_0.1%_at_node_step": fast["meets_accuracy"],
    }
    return {"quick": quick, "law": {"a": LAW.a, "b": LAW.b}, "step": STEP,
            "step_rows": step_rows, "scaling": scaling, "reference": reference,
            "accuracy_rows": accuracy_rows, "ivp_rows": ivp_rows,
            "transient_rows": transient_rows, "matched_step": matched["step"],
            "matched_after_kick": after_kick, "ratios": ratios, "goals": goals}


def format_table(report: dict) -> str:
    """The report as plain-text tables."""
    lines = [f"trapezoid, step {report['step']:g}, from a first-mode kick "
             "(CPU us per step: median, IQR)",
             f"{'mode':<12} {'m':>4} {'us/step':>9} {'IQR':>7} {'s/tau':>8}"]
    for r in report["step_rows"]:
        lines.append(f"{r['mode']:<12} {r['m']:>4} {r['us_per_step']['median']:>9.1f} "
                     f"{r['us_per_step']['iqr']:>7.1f} {r['s_per_time_unit']:>8.4f}")
    for mode, s in report["scaling"].items():
        lines.append(f"{mode}: log-log slope {s['loglog_slope']:.2f}; "
                     f"cost ~ {s['overhead_us']:.1f} us + {s['us_per_section']:.3f} us x m")
    ref = report["reference"]
    lines += ["", f"on the settled cycle (m = 80, a = {report['law']['a']:g}), last period of "
              f"a {ref['window']:g}-tau window; reference: trapezoid h={ref['step']:g} with "
              "Richardson",
              f"  amplitude {ref['amplitude']:.6f} (+-{ref['amplitude_error_estimate']:.1e}), "
              f"frequency {ref['frequency']:.5f} (+-{ref['frequency_error_estimate']:.1e})",
              f"{'solver':<22} {'amp err':>9} {'freq err':>9} {'s/tau':>9}"]
    for r in report["accuracy_rows"]:
        lines.append(f"{'trapezoid h=' + format(r['step'], 'g'):<22} "
                     f"{r['amplitude_error']:>9.1e} {r['frequency_error']:>9.1e} "
                     f"{r['s_per_time_unit']:>9.4f}  ({r['us_per_step']['median']:.1f} us/step)")
    for r in report["ivp_rows"]:
        name = f"{r['method']} rtol={r['rtol']:g}"
        lines.append(f"{name:<22} {r['amplitude_error']:>9.1e} {r['frequency_error']:>9.1e} "
                     f"{r['s_per_time_unit']:>9.3f}")
    lines.append("right after a kick (first "
                 f"{report['transient_rows'][0]['window']:g} tau from a first-mode shape):")
    kick = report["matched_after_kick"]
    lines.append(f"{'trapezoid h=' + format(report['matched_step'], 'g'):<22} {'':>9} {'':>9} "
                 f"{kick['s_per_time_unit']:>9.4f}  (from reset; building the solver: "
                 f"{kick['construction_ms']['median']:.1f} ms once)")
    for r in report["transient_rows"]:
        lines.append(f"{r['method'] + ' rtol=' + format(r['rtol'], 'g'):<22} {'':>9} {'':>9} "
                     f"{r['s_per_time_unit']:>9.3f}  ({r['steps']} steps)")
    lines.append("")
    for method, r in report["ratios"].items():
        lines.append(f"{method} rtol {r['rtol']:g}{'' if r['matched'] else ' (NOT matched)'} / "
                     f"trapezoid h={r['matched_step']:g} (matched accuracy): after a kick "
                     f"{r['after_kick']:.0f}x, on the settled cycle {r['on_cycle']:.0f}x "
                     f"(at the node's h={report['step']:g}: {r['on_cycle_at_node_step']:.0f}x)")
    lines.append("goals: " + ", ".join(f"{k} {'met' if v else 'NOT met'}"
                                       for k, v in report["goals"].items()))
    return "\n".join(lines)


def main(argv=None) -> int:
    return bench_main(__doc__, run, format_table,
                      prog="python -m bifmorph_nodes.tools.bench.integrator",
                      quick_help="short run (< 30 s)", argv=argv)


if __name__ == "__main__":
    raise SystemExit(main())
