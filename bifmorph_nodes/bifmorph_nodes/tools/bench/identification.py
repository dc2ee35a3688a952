"""Identification: the 2-DOF Monte Carlo spread of k1, k2 against the Cramer-Rao bound.

Run ``python -m bifmorph_nodes.tools.bench.identification [--quick] [--json]``.

The paper's experiment (Section 2.2): 9 Hopf points at b in [-2, 4] of the
2-DOF system with k1 = k2 = 0.9, noise sigma_a = 0.05 on a, 10,000 sets
refitted (:func:`core.identification.monte_carlo_two_dof`, batched
Gauss-Newton). Efficiency = CRB / std (1: the estimator extracts all the
information the design holds). Repeated over seeds for median and spread.
Its speed is compared in the same run with fitting sets one at a time
(:func:`core.identification.fit_two_dof_stiffness`, what the detector node
does per estimate) on the same design.
"""
from __future__ import annotations

import sys
import time

import numpy as np

from ...core.identification import (
    PAPER_B_VALUES,
    PAPER_SIGMA_A,
    PAPER_TRUE_K,
    fit_two_dof_stiffness,
    monte_carlo_two_dof,
)
from ...core.models.two_dof import TwoDofParameters, hopf_boundary_a
from .report import Row, bench_main, format_spread, summarize

#: Sets per Monte Carlo (the paper's 10,000).
SETS = 10_000
#: Sets fitted one at a time for the speed baseline.
SINGLE_FITS = 200
#: Goal: efficiency within 10 % of the bound (an efficient estimator is at 1).
EFFICIENCY_GOAL = 0.9


def _single_fits(count: int, seed: int) -> float:
    """CPU seconds per set of ``fit_two_dof_stiffness`` on ``count`` noisy sets."""
    b = np.asarray(PAPER_B_VALUES)
    a_true = hopf_boundary_a(b, TwoDofParameters(k1=PAPER_TRUE_K[0], k2=PAPER_TRUE_K[1]))
    rng = np.random.default_rng(seed)
    noisy = a_true + PAPER_SIGMA_A * rng.standard_normal((count, b.size))
    start = time.process_time()
    for a in noisy:
        fit_two_dof_stiffness(list(zip(a, b, strict=True)), sigma=PAPER_SIGMA_A)
    return (time.process_time() - start) / count


def run(quick: bool = False) -> dict:
    """Monte Carlo over several seeds; efficiency, wall time and the per-set speed-up.

    Parameters
    ----------
    quick : bool
        3 seeds instead of 7 (each Monte Carlo is well under a second).
    """
    seeds = range(3 if quick else 7)
    results, walls, cpus = [], [], []
    for seed in seeds:
        wall, cpu = time.perf_counter(), time.process_time()
        results.append(monte_carlo_two_dof(sets=SETS, seed=seed))
        walls.append(time.perf_counter() - wall)
        cpus.append(time.process_time() - cpu)
    single = [_single_fits(SINGLE_FITS, seed) for seed in seeds]
    batched = [c / SETS for c in cpus]
    crb = results[0].crb
    efficiency = [summarize(r.efficiency[i] for r in results) for i in range(2)]
    return {
        "quick": quick, "sets": SETS, "b_values": list(PAPER_B_VALUES),
        "sigma_a": PAPER_SIGMA_A, "true_k": list(PAPER_TRUE_K), "crb": list(crb),
        "std": [summarize(r.std[i] for r in results) for i in range(2)],
        "mean": [summarize(r.mean[i] for r in results) for i in range(2)],
        "efficiency": efficiency, "failures": sum(r.failures for r in results),
        "wall_s": summarize(walls),
        "us_per_set_batched": summarize(1e6 * c for c in batched),
        "us_per_set_single": summarize(1e6 * c for c in single),
        "speedup": summarize(s / b for s, b in zip(single, batched, strict=True)),
        "goal_met": all(e["median"] >= EFFICIENCY_GOAL for e in efficiency),
    }


def table_rows(report: dict) -> list[Row]:
    """Rows of the bench table."""
    rows = []
    for i, name in enumerate(("k1", "k2")):
        std = report["std"][i]
        rows.append(Row("identification", f"2-DOF Monte Carlo std of {name} "
                        f"({report['sets']} sets, sigma_a = {report['sigma_a']:g})",
                        format_spread(std, ".4f"), f"Cramer-Rao bound {report['crb'][i]:.4f}",
                        report["efficiency"][i]["median"], f">= {EFFICIENCY_GOAL:g}x",
                        report["efficiency"][i]["median"] >= EFFICIENCY_GOAL))
    rows.append(Row("identification", f"Monte Carlo of {report['sets']} sets: wall s "
                    "(us/set CPU)", f"{format_spread(report['wall_s'], '.3f')} "
                    f"({report['us_per_set_batched']['median']:.1f})",
                    f"one fit at a time {report['us_per_set_single']['median']:.0f} us/set",
                    report["speedup"]["median"]))
    return rows


def format_table(report: dict) -> str:
    return "\n".join(f"{r.figure}: {r.value}   {r.baseline}   {r.ratio_text}"
                     for r in table_rows(report))


def main(argv=None) -> int:
    return bench_main(__doc__, run, format_table,
                      prog="python -m bifmorph_nodes.tools.bench.identification",
                      quick_help="3 seeds instead of 7", argv=argv)


if __name__ == "__main__":
    sys.exit(main())
