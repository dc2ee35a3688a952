"""Errors and argument validators shared by the whole core.

Every check names the argument, the value it got and what is allowed, so the
same message can be shown by a node's parameter callback, by the CLI and by a
test (``"x_s must lie in (0, 1), got 1.5"``).
"""
from __future__ import annotations

import math
from numbers import Integral, Real


class BifmorphError(Exception):
    """Base class of every error raised by bifmorph."""


class ParameterError(BifmorphError, ValueError):
    """An argument or parameter value is outside what is allowed."""


class ConvergenceError(BifmorphError, RuntimeError):
    """An iterative method (Newton, continuation, fit) did not converge."""


def require_real(name: str, value, *, finite: bool = True) -> float:
    """Return ``value`` as a float, rejecting non-numbers and (by default) NaN/inf."""
    if isinstance(value, bool) or not isinstance(value, Real):
        raise ParameterError(f"{name} must be a real number, got {value!r}")
    value = float(value)
    if finite and not math.isfinite(value):
        raise ParameterError(f"{name} must be finite, got {value}")
    return value


def require_range(name: str, value, low: float = -math.inf, high: float = math.inf, *,
                  low_open: bool = False, high_open: bool = False,
                  finite: bool = True) -> float:
    """Return ``value`` as a float if it lies in the interval, else raise.

    The interval is written in the message with brackets showing which ends
    are open, e.g. ``"x_s must lie in (0, 1), got 1.5"``.
    """
    value = require_real(name, value, finite=finite)
    below = value <= low if low_open else value < low
    above = value >= high if high_open else value > high
    if below or above or math.isnan(value):  # NaN lies in no interval
        left = "(" if low_open else "["
        right = ")" if high_open else "]"
        raise ParameterError(
            f"{name} must lie in {left}{_fmt(low)}, {_fmt(high)}{right}, got {_fmt(value)}")
    return value


def require_positive(name: str, value, *, allow_zero: bool = False) -> float:
    """Return ``value`` as a float if it is > 0 (or >= 0 with ``allow_zero``)."""
    value = require_real(name, value)
    if value < 0 or (value == 0 and not allow_zero):
        allowed = ">= 0" if allow_zero else "> 0"
        raise ParameterError(f"{name} must be {allowed}, got {_fmt(value)}")
    return value


def require_int(name: str, value, *, minimum: int | None = None,
                maximum: int | None = None) -> int:
    """Return ``value`` as an int; floats that are not whole numbers are rejected."""
    if isinstance(value, bool):
        raise ParameterError(f"{name} must be an integer, got {value!r}")
    if isinstance(value, Real) and not isinstance(value, Integral):
        if not math.isfinite(float(value)) or float(value) != int(value):
            raise ParameterError(f"{name} must be an integer, got {value!r}")
    elif not isinstance(value, Integral):
        raise ParameterError(f"{name} must be an integer, got {value!r}")
    value = int(value)
    if minimum is not None and value < minimum:
        raise ParameterError(f"{name} must be an integer >= {minimum}, got {value}")
    if maximum is not None and value > maximum:
        raise ParameterError(f"{name} must be an integer <= {maximum}, got {value}")
    return value


def require_choice(name: str, value, choices) -> str:
    """Return ``value`` if it is one of ``choices``, else raise listing them."""
    if value not in choices:
        raise ParameterError(
            f"{name} must be one of {', '.join(map(str, choices))}; got {value!r}")
    return value


def require_sorted_finite(name: str, values, *, allow_empty: bool = False) -> tuple[float, ...]:
    """Return a tuple of finite floats in strictly increasing order, else raise."""
    values = tuple(require_real(f"{name}[{i}]", v) for i, v in enumerate(values))
    if not values and not allow_empty:
        raise ParameterError(f"{name} must not be empty")
    for i in range(1, len(values)):
        if values[i] <= values[i - 1]:
            raise ParameterError(
                f"{name} must be strictly increasing, got {list(values)} "
                f"({_fmt(values[i])} after {_fmt(values[i - 1])})")
    return values


def _fmt(value: float) -> str:
    return f"{value:g}" if math.isfinite(value) else str(value)
