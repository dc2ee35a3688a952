"""``bifmorph boundary``: Hopf or pitchfork points of the origin in the gain plane (a, b).

At each ``--b`` the first instability met when ``a`` moves away from
``--a-start`` (as the scheduler does), or the curve over ``--b-range``
followed by pseudo-arclength continuation and solved at ``--points``
equally spaced ``b``; for the continuous loop (the paper's) or the sampled
loop the ROS nodes run. ``--json`` prints points that ``bifmorph identify
--points`` reads back.
"""
from __future__ import annotations

import numpy as np

from ..core.analysis.boundary import hopf_point, pitchfork_point
from ..core.analysis.continuation import continue_boundary
from ..core.validation import ConvergenceError, require_int, require_real, require_sorted_finite
from ._common import (
    add_json_argument,
    add_loop_arguments,
    add_model_arguments,
    build_loop,
    build_plant,
    dump_json,
    format_table,
    point_dict,
)

#: Points solved over ``--b-range`` by default.
DEFAULT_POINTS = 11


def register(subparsers) -> None:
    parser = subparsers.add_parser("boundary", help="Hopf / pitchfork points in the (a, b) plane",
                                   description=__doc__.split("\n\n")[0])
    add_model_arguments(parser)
    add_loop_arguments(parser)
    where = parser.add_mutually_exclusive_group(required=True)
    where.add_argument("--b", type=float, nargs="+", metavar="B",
                       help="gains b (strictly increasing) at which to find the point")
    where.add_argument("--b-range", type=float, nargs=2, metavar=("LO", "HI"),
                       help="follow the boundary by continuation over LO <= b <= HI")
    parser.add_argument("--points", type=int, default=DEFAULT_POINTS, metavar="N",
                        help="--b-range: b values solved (default %(default)s)")
    parser.add_argument("--kind", choices=("hopf", "pitchfork"), default="hopf",
                        help="bifurcation (default %(default)s)")
    parser.add_argument("--a-start", type=float, default=0.0, metavar="A",
                        help="--b: stable a from which a moves to negative values "
                             "(default 0, the open loop; e.g. -2 for the 2-DOF at b = 1)")
    add_json_argument(parser)
    parser.set_defaults(func=run)


def compute(args):
    """``(model description, loop, points)`` for parsed arguments."""
    plant, description = build_plant(args)
    loop = build_loop(args)
    if args.b is not None:
        b_values = require_sorted_finite("--b", args.b)
        a_start = require_real("--a-start", args.a_start)
        try:
            points = [pitchfork_point(plant, b, loop) if args.kind == "pitchfork"
                      else hopf_point(plant, b, loop, a_start=a_start) for b in b_values]
        except ConvergenceError as error:
            raise ConvergenceError(f"{error} (give --a-start inside the stable region)") \
                from None
    else:
        lo, hi = require_sorted_finite("--b-range", args.b_range)
        count = require_int("--points", args.points, minimum=2)
        points = list(continue_boundary(plant, loop, b_values=np.linspace(lo, hi, count),
                                        kind=args.kind))
    return description, loop, points


def run(args) -> int:
    description, loop, points = compute(args)
    if args.json:
        print(dump_json({"model": description, "loop": loop.describe(), "kind": args.kind,
                         "points": [point_dict(p) for p in points]}))
        return 0
    print(f"{args.kind} points, {description['model']} model, {loop.describe()} loop")
    rows = [[p.kind, f"{p.b:.6g}", f"{p.a:.8g}", f"{p.frequency:.6g}",
             f"[{p.interval[0]:.8g}, {p.interval[1]:.8g}]", p.status] for p in points]
    print(format_table(["kind", "b", "a", "omega (rad/tau)", "a interval", "status"], rows))
    return 0
