"""Drawn axes with labelled ticks for Rerun's 2D views (they have none of their own).

Rerun's ``Spatial2DView`` shows points and lines without axes, ticks or
numbers, so a plot of the (a, b) plane read as a cloud in empty space
(issue 16). :class:`PlotAxes` draws a frame with ticks at round numbers,
the numbers beside them and the axis titles, under ``ROOT/axes``, in the
data's own coordinates (so the y-flipping display transform on ``ROOT``
applies to them too). The frame grows to cover every value drawn so far and
is redrawn (static: the latest frame holds for the whole run) only when its
ticks change, together with that transform: a fixed y stretch, or one that
keeps the frame's shape (``aspect``) whatever the data's units and extent.
"""
from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np
import rerun as rr

#: Sub-path of a plot's root holding its axes.
AXES = "axes"
#: Colour of the frame, ticks and numbers (grey: under the data, readable on dark and light).
AXIS_COLOR = (170, 170, 170)
#: Ticks per axis the spacing aims at (a round step of 1, 2 or 5 times a power of ten):
#: at 5 the numbers of the narrow panel view ran into each other in the web viewer.
TICK_TARGET = 4
#: Tick length and the gap to the numbers, as fractions of the other axis's span.
TICK_FRACTION = 0.02
LABEL_FRACTION = 0.06


def nice_step(span: float, target: int = TICK_TARGET) -> float:
    """A round tick step (1, 2 or 5 x 10^k) giving about ``target`` ticks over ``span``."""
    raw = span / max(1, target)
    power = 10.0 ** math.floor(math.log10(raw))
    return next(m * power for m in (1.0, 2.0, 5.0, 10.0) if m * power >= raw * (1 - 1e-9))


def nice_range(low: float, high: float, target: int = TICK_TARGET
               ) -> tuple[float, float, float]:
    """``(start, stop, step)``: round ticks from ``start`` to ``stop`` covering [low, high].

    A zero span (one value) is widened by 10 % of the value, or by 1 at zero.
    """
    if not high > low:
        half = 0.1 * abs(low) or 1.0
        low, high = low - half, high + half
    step = nice_step(high - low, target)
    return math.floor(low / step) * step, math.ceil(high / step) * step, step


def tick_text(value: float, step: float) -> str:
    """A tick number with as many decimals as the step needs (no ``-0``)."""
    decimals = max(0, -math.floor(math.log10(step) + 1e-9))
    text = f"{value:.{decimals}f}"
    return "0" if float(text) == 0.0 else text


class PlotAxes:
    """Frame, ticks, numbers and titles of one 2D plot, grown with its data.

    Parameters
    ----------
    root : str
        The plot's entity root (its view shows ``root/**``).
    x_title, y_title : str
        Axis titles, e.g. ``"a"`` and ``"b"``.
    stretch : float or None
        y is drawn this many times taller than x; ``None``: as much as makes the
        frame ``aspect`` times as tall as wide.
    aspect : float
        Height over width of the drawn frame when ``stretch`` is ``None``.
    """

    def __init__(self, root: str, x_title: str, y_title: str, *,
                 stretch: float | None = None, aspect: float = 1.0):
        self.root = root
        self.path = f"{root}/{AXES}"
        self.x_title, self.y_title = x_title, y_title
        self.stretch, self.aspect = stretch, aspect
        self.low = np.array([math.inf, math.inf])
        self.high = -self.low
        self._drawn: tuple | None = None

    def include(self, points: Iterable) -> None:
        """Extend the covered extent by ``[(x, y), ...]`` (non-finite ones ignored)."""
        array = np.asarray(list(points) if not isinstance(points, np.ndarray) else points,
                           dtype=float).reshape(-1, 2)
        array = array[np.isfinite(array).all(axis=1)]
        if len(array):
            self.low = np.minimum(self.low, array.min(axis=0))
            self.high = np.maximum(self.high, array.max(axis=0))

    def ticks(self) -> tuple[tuple[float, float, float], tuple[float, float, float]] | None:
        """``((x0, x1, dx), (y0, y1, dy))`` of the frame, or None before any data."""
        if not np.isfinite(self.low).all():
            return None
        # fewer ticks on a flat frame's y axis, so its numbers do not overlap
        y_ticks = max(3, round(TICK_TARGET * min(1.0, self._height_over_width())))
        return (nice_range(self.low[0], self.high[0]),
                nice_range(self.low[1], self.high[1], y_ticks))

    def _height_over_width(self) -> float:
        """The drawn frame's height over its width, before it is rounded to ticks."""
        if self.stretch is None:
            return self.aspect
        width, height = self.high - self.low
        return self.stretch * height / width if width > 0 and height > 0 else 1.0

    def display_stretch(self) -> float:
        """How many times taller than x the root's transform draws y (1 before any data)."""
        return self._stretch(self.ticks())

    def _stretch(self, ticks) -> float:
        if self.stretch is not None:
            return self.stretch
        if ticks is None:
            return 1.0
        (x0, x1, _), (y0, y1, _) = ticks
        return self.aspect * (x1 - x0) / (y1 - y0)

    def draw(self, recording: rr.RecordingStream) -> bool:
        """Log the frame and the y-flipping transform if the ticks changed; True if logged."""
        ticks = self.ticks()
        if ticks is None or ticks == self._drawn:
            return False
        self._drawn = ticks
        recording.log(self.root, rr.Transform3D(scale=[1.0, -self._stretch(ticks), 1.0]),
                      static=True)
        (x0, x1, dx), (y0, y1, dy) = ticks
        xs = np.arange(round((x1 - x0) / dx) + 1) * dx + x0
        ys = np.arange(round((y1 - y0) / dy) + 1) * dy + y0
        tick_x, tick_y = TICK_FRACTION * (y1 - y0), TICK_FRACTION * (x1 - x0)
        frame = [[(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)]]
        frame += [[(x, y0), (x, y0 - tick_x)] for x in xs]
        frame += [[(x0, y), (x0 - tick_y, y)] for y in ys]
        recording.log(self.path, rr.LineStrips2D(frame, colors=[AXIS_COLOR], radii=[-0.75],
                                                 draw_order=-10.0), static=True)
        gap_x, gap_y = LABEL_FRACTION * (y1 - y0), LABEL_FRACTION * (x1 - x0)
        recording.log(f"{self.path}/x_ticks", rr.Points2D(
            [(x, y0 - gap_x) for x in xs], labels=[tick_text(x, dx) for x in xs],
            colors=[AXIS_COLOR], radii=[-0.5], show_labels=True), static=True)
        recording.log(f"{self.path}/y_ticks", rr.Points2D(
            [(x0 - 1.5 * gap_y, y) for y in ys], labels=[tick_text(y, dy) for y in ys],
            colors=[AXIS_COLOR], radii=[-0.5], show_labels=True), static=True)
        recording.log(f"{self.path}/titles", rr.Points2D(
            [(0.5 * (x0 + x1), y0 - 2.5 * gap_x), (x0 - 3.5 * gap_y, 0.5 * (y0 + y1))],
            labels=[self.x_title, self.y_title], colors=[AXIS_COLOR], radii=[-0.5],
            show_labels=True), static=True)
        return True
