"""Arguments shared by the ``boundary``, ``simulate``, ``identify`` and ``paper`` subcommands.

The model (``--model panel | two-dof`` with its parameters and damage), the
loop (``--loop continuous | sampled``, ``--period``, ``--latency``) and the
output conventions (``--json`` or a table). Values are handed to the core's
own frozen dataclasses one field at a time, so that the core's validation
message is reported with the flag that carried the bad value
(``--sensor-location: x_s (sensor_location) must lie in (0, 1), got 1.5``).
"""
from __future__ import annotations

import json
import math
from dataclasses import asdict, replace

from ..core.analysis.boundary import BoundaryPoint
from ..core.analysis.stability import CONTINUOUS, SampledLoop
from ..core.models.panel import DamageRegion, PanelModel, PanelParameters
from ..core.models.two_dof import TwoDofModel, TwoDofParameters
from ..core.validation import ParameterError, require_positive

#: Models the subcommands know.
MODELS = ("panel", "two-dof")
#: Loops the subcommands know.
LOOPS = ("continuous", "sampled")
#: Default control period h (DESIGN.md: the sampled boundary is 0.37 % from the
#: continuous one at h = 0.0005; the plant node's default too).
DEFAULT_PERIOD = 0.0005

#: Panel flags -> PanelParameters fields.
PANEL_FLAGS = {
    "sections": "--sections", "flow_velocity": "--flow-velocity",
    "inplane_load": "--inplane-load", "poisson_ratio": "--poisson-ratio",
    "mass_ratio": "--mass-ratio", "sensor_location": "--sensor-location",
    "actuator_location": "--actuator-location",
}
#: 2-DOF flags -> TwoDofParameters fields.
TWO_DOF_FLAGS = {"k1": "--k1", "k2": "--k2"}


def add_model_arguments(parser) -> None:
    """``--model`` and the parameters of both models (defaults: the paper's)."""
    group = parser.add_argument_group("model")
    group.add_argument("--model", choices=MODELS, default="panel",
                       help="structure: the aeroelastic panel (Eq. (11)) or the 2-DOF system "
                            "(Eq. (5)); default %(default)s")
    group.add_argument("--damage", action="append", default=None, metavar="X:WIDTH:LEVEL",
                       help="panel: stiffness loss LEVEL in [0, 1) over WIDTH centred at X "
                            "(fractions of the length; repeatable; the paper's one section is "
                            "0.0125 at m = 80)")
    group.add_argument("--sections", type=int, default=None, help="panel: sections m (80)")
    group.add_argument("--flow-velocity", type=float, default=None,
                       help="panel: lambda (100)")
    group.add_argument("--inplane-load", type=float, default=None,
                       help="panel: R_x (-pi^2)")
    group.add_argument("--poisson-ratio", type=float, default=None, help="panel: nu (0.252)")
    group.add_argument("--mass-ratio", type=float, default=None, help="panel: mu/M (0.01)")
    group.add_argument("--sensor-location", type=float, default=None,
                       help="panel: x_s in (0, 1) (0.5)")
    group.add_argument("--actuator-location", type=float, default=None,
                       help="panel: x_a in (0, 1) (0.5)")
    group.add_argument("--k1", type=float, default=None, help="two-dof: stiffness k1 (1)")
    group.add_argument("--k2", type=float, default=None, help="two-dof: stiffness k2 (1)")


def add_loop_arguments(parser, *, latency: bool = True) -> None:
    """``--loop``, ``--period`` and (optionally) ``--latency``."""
    group = parser.add_argument_group("loop")
    group.add_argument("--loop", choices=LOOPS, default="continuous",
                       help="the paper's continuous feedback or the sampled (zero-order hold) "
                            "loop the ROS nodes run; default %(default)s")
    group.add_argument("--period", type=float, default=DEFAULT_PERIOD, metavar="H",
                       help="control period h (tau); default %(default)s")
    if latency:
        group.add_argument("--latency", type=int, default=0, metavar="D",
                           help="sampled: samples between reading and force; default 0")


def add_json_argument(parser) -> None:
    parser.add_argument("--json", action="store_true", help="print JSON on stdout")


def parse_damage(text: str) -> DamageRegion:
    """``"X:WIDTH:LEVEL"`` -> :class:`DamageRegion` (errors name ``--damage``)."""
    parts = text.split(":")
    try:
        if len(parts) != 3:
            raise ValueError
        location, width, level = (float(p) for p in parts)
    except ValueError:
        raise ParameterError(f"--damage must be X:WIDTH:LEVEL (three numbers), "
                             f"got {text!r}") from None
    try:
        return DamageRegion(location=location, width=width, level=level)
    except ParameterError as error:
        raise ParameterError(f"--damage {text!r}: {error}") from None


def _with_flags(params, flags: dict[str, str], args):
    """``params`` with every given flag's value, each validated under its flag's name."""
    for field, flag in flags.items():
        value = getattr(args, field, None)
        if value is None:
            continue
        try:
            params = replace(params, **{field: value})
        except ParameterError as error:
            raise ParameterError(f"{flag}: {error}") from None
    return params


def _reject_foreign(args, flags, model: str) -> None:
    for field, flag in flags.items():
        if getattr(args, field, None) is not None:
            raise ParameterError(f"{flag} does not apply to --model {model}")


def model_parameters(args) -> PanelParameters | TwoDofParameters:
    """The parameters of ``--model`` given on the command line (the paper's otherwise).

    Raises
    ------
    ParameterError
        For a bad value, or a flag of the other model.
    """
    if args.model == "panel":
        _reject_foreign(args, TWO_DOF_FLAGS, "panel")
        damage = tuple(parse_damage(text) for text in (args.damage or ()))
        return _with_flags(PanelParameters(damage=damage), PANEL_FLAGS, args)
    _reject_foreign(args, PANEL_FLAGS, "two-dof")
    if args.damage:
        raise ParameterError("--damage does not apply to --model two-dof (use --k1, --k2)")
    return _with_flags(TwoDofParameters(), TWO_DOF_FLAGS, args)


def build_plant(args):
    """``(plant, description)`` for ``--model`` (parameters: :func:`model_parameters`).

    The description is the parameters as a JSON-ready dict with a ``"model"`` key.
    """
    params = model_parameters(args)
    if isinstance(params, PanelParameters):
        return PanelModel(params), {"model": "panel", **asdict(params)}
    return TwoDofModel(params), {"model": "two-dof", **asdict(params)}


def build_loop(args):
    """The loop descriptor for ``--loop``, ``--period``, ``--latency``."""
    latency = getattr(args, "latency", 0)
    if args.loop == "continuous":
        if latency:
            raise ParameterError(f"--latency needs --loop sampled, got --latency {latency}")
        return CONTINUOUS
    try:
        return SampledLoop(period=args.period, latency=latency)
    except ParameterError as error:
        flag = "--latency" if "latency" in str(error) else "--period"
        raise ParameterError(f"{flag}: {error}") from None


def require_period(args) -> float:
    """``--period`` as a positive float (also the integration step of a continuous run)."""
    return require_positive("--period", args.period)


def point_dict(point: BoundaryPoint) -> dict:
    """A boundary point in the JSON form ``bifmorph identify --points`` reads."""
    return {"kind": point.kind, "a": point.a, "b": point.b, "frequency": point.frequency,
            "a_lower": point.interval[0], "a_upper": point.interval[1],
            "precision": point.precision, "status": point.status,
            "unstable_change": point.unstable_change, "loop": point.loop.describe()}


def _finite_or_none(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _finite_or_none(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite_or_none(v) for v in value]
    return value


def dump_json(payload) -> str:
    """Strict JSON (NaN and inf become null) with two-space indentation."""
    return json.dumps(_finite_or_none(payload), indent=2)


def format_table(headers: list[str], rows: list[list]) -> str:
    """A plain aligned text table (numbers formatted by the caller)."""
    cells = [headers] + [[str(c) for c in row] for row in rows]
    widths = [max(len(row[i]) for row in cells) for i in range(len(headers))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)).rstrip()
             for row in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)
