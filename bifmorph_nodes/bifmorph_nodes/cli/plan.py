"""``bifmorph plan``: stations, b values and tolerances for a damage map of the panel.

Chooses ``--stations K`` station positions (or uses ``--at X ...``), the ``b``
of each pitchfork point and its sweep tolerance within ``--budget`` (a point
at the sweep's default tolerance 1e-3 costs 1, each halving doubles it), so
that every candidate location is identifiable with the best worst-case
Cramér-Rao bound on the level (core.identification.planner says how). Writes
the plant/scheduler parameter file (``--output``), prints the bound along the
panel and plots it (``--plot``).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

from ..core.analysis.stability import SampledLoop
from ..core.identification.damage_map import MAP_MODEL_ERROR
from ..core.identification.planner import (
    DEFAULT_B_GRID,
    DEFAULT_STATION_GRID,
    DEFAULT_TOLERANCES,
    LOCATION_RESOLUTION,
    REFERENCE_LEVEL,
    plan_interrogation,
)
from ..core.models.panel import DEFAULT_SECTIONS, PanelParameters
from ..core.validation import ParameterError
from ._common import DEFAULT_PERIOD, add_json_argument, dump_json, format_table


def register(subparsers) -> None:
    parser = subparsers.add_parser("plan", help="plan a multi-station interrogation",
                                   description=__doc__.split("\n\n")[0])
    which = parser.add_mutually_exclusive_group(required=True)
    which.add_argument("--stations", type=int, metavar="K", help="number of stations to place")
    which.add_argument("--at", type=float, nargs="+", metavar="X",
                       help="use exactly these station positions")
    parser.add_argument("--budget", type=float, default=20.0, metavar="N",
                        help="budget in default-tolerance points (default %(default)s)")
    parser.add_argument("--b-grid", type=float, nargs="+", default=list(DEFAULT_B_GRID),
                        metavar="B", help="b values offered (default %(default)s)")
    parser.add_argument("--station-grid", type=float, nargs="+",
                        default=list(DEFAULT_STATION_GRID), metavar="X",
                        help="station positions offered (default every 1/20)")
    parser.add_argument("--tolerances", type=float, nargs="+", default=list(DEFAULT_TOLERANCES),
                        metavar="T", help="sweep tolerances offered (default %(default)s)")
    parser.add_argument("--sections", type=int, default=DEFAULT_SECTIONS,
                        help="panel sections m (default %(default)s)")
    parser.add_argument("--period", type=float, default=DEFAULT_PERIOD, metavar="H",
                        help="control period of the nodes' sampled loop (default %(default)s)")
    parser.add_argument("--reference-level", type=float, default=REFERENCE_LEVEL,
                        help="damage level of the separation test (default %(default)s)")
    parser.add_argument("--resolution", type=float, default=LOCATION_RESOLUTION,
                        help="locations closer than this need not be told apart "
                             "(default %(default)s)")
    parser.add_argument("--model-error", type=float, default=MAP_MODEL_ERROR, metavar="E",
                        help="the map's relative model error, added to each point's sigma "
                             "(the detector's map_model_error; default %(default)s)")
    parser.add_argument("--output", type=Path, default=Path("plan.yaml"),
                        help="parameter file to write (default %(default)s)")
    parser.add_argument("--plot", type=Path, default=Path("plan.png"),
                        help="PNG of the bound along the panel (default %(default)s)")
    add_json_argument(parser)
    parser.set_defaults(func=run)


def run(args) -> int:
    try:
        params = PanelParameters(sections=args.sections)
    except ParameterError as error:
        raise ParameterError(f"--sections: {error}") from None
    try:
        loop = SampledLoop(args.period, hold="integrator")
    except ParameterError as error:
        raise ParameterError(f"--period: {error}") from None
    at = args.at
    grid = sorted(set(args.station_grid) | set(at or ()))
    plan = plan_interrogation(params, station_count=args.stations, stations=at,
                              budget=args.budget, loop=loop, station_grid=grid,
                              b_grid=sorted(args.b_grid), tolerances=args.tolerances,
                              reference_level=args.reference_level,
                              resolution=args.resolution, model_error=args.model_error)
    write_parameters(plan, args.output)
    plot_bounds(plan, args.plot)
    if args.json:
        print(dump_json({
            "stations": list(plan.stations), "cost": plan.cost, "budget": plan.budget,
            "model_error": plan.model_error,
            "points": [vars(p) for p in plan.points],
            "locations": plan.locations.tolist(), "level_sd": plan.bounds.tolist(),
            "separation_chi2": plan.separation.tolist(),
            "output": str(args.output), "plot": str(args.plot)}))
        return 0
    print(f"plan: {len(plan.points)} pitchfork points at stations "
          f"{', '.join(f'{x:g}' for x in plan.stations)}; cost {plan.cost:g} of {plan.budget:g}; "
          f"sigma includes the map's model error {plan.model_error:g}")
    print(format_table(["station", "b", "a*", "tolerance", "sigma"],
                       [[f"{p.station:g}", f"{p.b:g}", f"{p.a:.5g}", f"{p.tolerance:g}",
                         f"{p.sigma:.3g}"] for p in plan.points]))
    print()
    print(format_table(
        ["x", "level sd (CRB)", "separation chi2", "identifiable"],
        [[f"{x:.4g}", f"{sd:.3g}" if np.isfinite(sd) else "inf", f"{sep:.3g}",
          "yes" if np.isfinite(sd) else "no"]
         for x, sd, sep in zip(plan.locations, plan.bounds, plan.separation, strict=True)]))
    unidentifiable = int(np.count_nonzero(~plan.identifiable))
    print(f"\nworst bound {plan.worst_bound:.3g}; {unidentifiable} of {len(plan.locations)} "
          f"candidates not identifiable; wrote {args.output} and {args.plot}")
    return 0


def write_parameters(plan, path: Path) -> None:
    """The plant/scheduler ROS parameter file of the plan."""
    header = ("# bifmorph plan: pitchfork points; criterion: minimax CRB of the level with a\n"
              f"# chi2 separation test, map model error {plan.model_error:g}; worst level sd "
              f"{plan.worst_bound:.4g}, cost {plan.cost:g} of {plan.budget:g}\n")
    Path(path).write_text(header + yaml.safe_dump(plan.parameters(), sort_keys=False))


def plot_bounds(plan, path: Path) -> None:
    """Level sd along the panel (unidentifiable candidates marked), stations as lines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    ok = plan.identifiable
    ax.semilogy(plan.locations[ok], plan.bounds[ok], "o-", label="CRB sd of the level")
    if (~ok).any():
        top = plan.bounds[ok].max() * 3 if ok.any() else 1.0
        ax.semilogy(plan.locations[~ok], np.full(np.count_nonzero(~ok), top), "rx",
                    label="not identifiable")
    for x in plan.stations:
        ax.axvline(x, color="0.6", linestyle="--", linewidth=1)
    ax.set_xlim(0, 1)
    ax.set_xlabel("damage location x")
    ax.set_ylabel("level standard deviation")
    ax.set_title(f"plan: stations {', '.join(f'{x:g}' for x in plan.stations)}")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
