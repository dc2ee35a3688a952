"""``bifmorph identify``: damage estimates from measured boundary points.

``--points FILE.json`` holds a list of objects with ``a``, ``b``,
``a_lower``, ``a_upper`` (and optionally ``confidence_level``, default
0.95, 1 or null accepted, and ``confirmed``), or an object whose
``"points"`` key holds that list (what ``bifmorph demo`` and ``bifmorph
boundary --json`` write). Unconfirmed points are used and flag the estimate
low confidence, as in the detector. Three estimators:

- ``--model panel``: model-based fit of one-section damage at every
  candidate node, with the locations the points cannot see;
- ``--baseline FILE.json``: model-less comparison with a measured healthy
  boundary (Section 5; any model);
- ``--model two-dof``: least-squares ``(k1, k2)`` on Eq. (7) (``--k1 --k2``:
  the starting guess).

The panel's points are taken as measured on the continuous loop unless
``--period`` (or ``--loop sampled``) says they come from a sampled loop, or
the points themselves carry one ``control_period`` (as the demo's do).
"""
from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path
from types import SimpleNamespace

from ..core.identification import (
    PanelDamageIdentifier,
    as_observations,
    compare_boundaries,
    fit_two_dof_stiffness,
    flag_unconfirmed,
)
from ..core.validation import ParameterError, require_real
from ._common import (
    DEFAULT_PERIOD,
    add_json_argument,
    add_loop_arguments,
    add_model_arguments,
    build_loop,
    dump_json,
    format_table,
    model_parameters,
)


def register(subparsers) -> None:
    parser = subparsers.add_parser("identify", help="damage estimate from measured points",
                                   description=__doc__.split("\n\n")[0])
    parser.add_argument("--points", type=Path, required=True, metavar="FILE.json",
                        help="measured boundary points")
    parser.add_argument("--baseline", type=Path, default=None, metavar="FILE.json",
                        help="measured healthy boundary: model-less comparison")
    parser.add_argument("--shift-per-level", type=float, default=None, metavar="S",
                        help="--baseline: relative shift per unit damage level, to grade it "
                             "(one section at x = 1/2 of the panel: -0.995)")
    add_model_arguments(parser)
    add_loop_arguments(parser)
    parser.set_defaults(loop=None, period=None)
    add_json_argument(parser)
    parser.set_defaults(func=run)


def load_points(path: Path, flag: str) -> list[SimpleNamespace]:
    """Points from a JSON file (a list, or an object with ``"points"``), as records."""
    try:
        data = json.loads(path.read_text())
    except OSError as error:
        raise ParameterError(f"{flag}: cannot read {str(path)!r}: {error.strerror}") from None
    except json.JSONDecodeError as error:
        raise ParameterError(f"{flag}: {str(path)!r} is not JSON: {error}") from None
    if isinstance(data, dict) and "points" in data:
        data = data["points"]
    if not isinstance(data, list) or not all(isinstance(p, dict) for p in data):
        raise ParameterError(f"{flag}: {str(path)!r} must hold a list of objects with a, b, "
                             f"a_lower, a_upper (or an object with key \"points\")")
    return [SimpleNamespace(**p) for p in data]


def _loop_for(args, records):
    """The loop of the measurements: sampled when only ``--period`` is given, or when
    neither ``--loop`` nor ``--period`` is and the points carry one ``control_period``
    (``bifmorph demo``'s points.json)."""
    period = args.period
    if args.loop is None and period is None:
        periods = {getattr(p, "control_period", None) for p in records}
        if len(periods) == 1 and isinstance(h := periods.pop(), (int, float)) and h > 0:
            period = h
    loop = args.loop or ("sampled" if period is not None else "continuous")
    period = DEFAULT_PERIOD if period is None else period
    return build_loop(argparse.Namespace(**{**vars(args), "loop": loop, "period": period}))


def estimate(args) -> dict:
    """The estimate as a JSON-ready dict (``estimator`` names which one ran)."""
    records = load_points(args.points, "--points")
    points = as_observations(records, "--points")
    if args.baseline is not None:
        baseline = as_observations(load_points(args.baseline, "--baseline"), "--baseline")
        shift = (None if args.shift_per_level is None
                 else require_real("--shift-per-level", args.shift_per_level))
        result = compare_boundaries(points, baseline, shift_per_level=shift)
        return {"estimator": "model-less", **dataclasses.asdict(result)}
    params = model_parameters(args)
    if args.model == "two-dof":
        fit = fit_two_dof_stiffness(points, params)
        return {"estimator": "two-dof", **dataclasses.asdict(fit)}
    identifier = PanelDamageIdentifier(params, _loop_for(args, records))
    result = flag_unconfirmed(identifier.identify(points), points)
    return {"estimator": "model-based", "loop": identifier.loop.describe(),
            **dataclasses.asdict(result)}


def format_estimate(result: dict) -> str:
    """The readable form of :func:`estimate`'s result."""
    if result["estimator"] == "two-dof":
        rows = [["k1", f"{result['k1']:.6g}", f"{result['k1_std']:.3g}"],
                ["k2", f"{result['k2']:.6g}", f"{result['k2_std']:.3g}"],
                ["rms residual in a", f"{result['residual_rms']:.3g}", ""],
                ["Gauss-Newton iterations", result["iterations"], ""]]
        return "2-DOF least squares on Eq. (7)\n" + format_table(["quantity", "value", "std"],
                                                                  rows)
    rows = [["method", result["method"], ""],
            ["damage detected", "yes" if result["damage_detected"] else "no", ""],
            ["boundary shift (%)", f"{100 * result['boundary_shift']:+.3f}", ""],
            ["best level", f"{result['best_level']:.4g}", f"{result['best_level_std']:.3g}"],
            ["points used", result["points_used"], ""],
            ["low confidence", "yes" if result["low_confidence"] else "no", ""]]
    if result["method"] == "model-based":
        rows.insert(3, ["best location x", f"{result['best_location']:.4g}",
                        f"{result['best_location_std']:.3g}"])
    return (format_table(["quantity", "value", "std"], rows) + "\n" + result["summary"])


def run(args) -> int:
    result = estimate(args)
    print(dump_json(result) if args.json else format_estimate(result))
    return 0
