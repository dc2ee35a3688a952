"""What the views keep between messages: the sim clock, column batches, portraits, problems."""
from __future__ import annotations

import math
from collections import Counter, deque
from collections.abc import Callable, Sequence

import numpy as np
import rerun as rr

from .entities import TIMELINE, WALL_CLOCK_STAMP, is_finite_number


class ProblemLog:
    """Counts malformed or missing input by (source, kind) and reports each kind once.

    Parameters
    ----------
    report : callable
        ``report(text)`` for the first occurrence of each kind (e.g. a logger's warn).
    """

    def __init__(self, report: Callable[[str], None]):
        self._report = report
        self.counts: Counter[tuple[str, str]] = Counter()

    def note(self, source: str, kind: str, detail: str = "") -> bool:
        """Count one problem; report it if it is the first of its kind. True if first."""
        key = (source, kind)
        self.counts[key] += 1
        if self.counts[key] == 1:
            self._report(f"{source}: {kind}{': ' + detail if detail else ''} "
                         f"(reported once, counted from now on)")
            return True
        return False

    def summary(self) -> str:
        """One line: every kind with its count, or ``no malformed input``."""
        if not self.counts:
            return "no malformed input"
        return "; ".join(f"{source}: {kind} x{count}"
                         for (source, kind), count in sorted(self.counts.items()))


def common_length(source: str, problems: ProblemLog, **arrays) -> int:
    """Length shared by the arrays; a mismatch is noted and the shortest wins."""
    lengths = {name: len(values) for name, values in arrays.items()}
    shortest = min(lengths.values()) if lengths else 0
    if len(set(lengths.values())) > 1:
        problems.note(source, "mismatched array lengths",
                      ", ".join(f"{name}={n}" for name, n in lengths.items()))
    return shortest


class SimClock:
    """Sim time for every message: its own ``sim_time``, its stamp, or the latest known.

    Samples, shapes and plant status carry sim time; the plant stamps headers
    with it too (``/clock``: 1 s = 1 tau). A stamp that is zero, non-finite or
    wall-clock (>= :data:`WALL_CLOCK_STAMP`) falls back to the latest sim time.
    Commands are placed at the sample they answer.
    """

    def __init__(self):
        self.latest = 0.0
        self._sample_step: int | None = None
        self._sample_time = 0.0
        self._period = math.nan

    def observe(self, sim_time: float) -> float:
        """A message's own sim time; returns the time to log it at."""
        if is_finite_number(sim_time) and 0.0 <= sim_time < WALL_CLOCK_STAMP:
            self.latest = float(sim_time)
        return self.latest

    def observe_sample(self, step: int, sim_time: float, period: float) -> float:
        """A sensor sample: remembers step, time and period for :meth:`at_step`."""
        t = self.observe(sim_time)
        self._sample_step, self._sample_time = step, t
        if is_finite_number(period) and period > 0.0:
            self._period = float(period)
        return t

    def at_step(self, step: int, stamp: float) -> float:
        """Time of sample ``step`` (commands), from the last sample and the period."""
        if self._sample_step is not None and is_finite_number(self._period):
            return self._sample_time + (step - self._sample_step) * self._period
        return self.from_stamp(stamp)

    def from_stamp(self, stamp: float) -> float:
        """A header stamp in seconds, if it is sim time; else the latest sim time."""
        if is_finite_number(stamp) and 0.0 < stamp < WALL_CLOCK_STAMP:
            return float(stamp)
        return self.latest


class ColumnBatch:
    """Buffers scalar samples of a few entities and sends them as columns.

    ``append`` is O(1) (list appends); :meth:`flush` sends one chunk per
    entity with ``send_columns`` and empties the buffer. The monitor flushes
    after every drain of its subscriptions (every ``flush_period`` wall
    seconds, at most one subscription depth of samples).

    Parameters
    ----------
    paths : sequence of str
        Entity paths, one per value passed to :meth:`append`.
    """

    def __init__(self, paths: Sequence[str]):
        self.paths = tuple(paths)
        self._times: list[float] = []
        self._values: list[list[float]] = [[] for _ in self.paths]
        self.sent = 0

    def append(self, t: float, *values: float) -> None:
        self._times.append(t)
        for column, value in zip(self._values, values, strict=True):
            column.append(value)

    def extend(self, times: np.ndarray, *columns: np.ndarray) -> None:
        """Append many rows at once (one array per entity)."""
        self._times.extend(times.tolist())
        for column, values in zip(self._values, columns, strict=True):
            column.extend(values.tolist())

    def __len__(self) -> int:
        return len(self._times)

    def flush(self, recording: rr.RecordingStream) -> int:
        """Send the buffered samples; returns how many were sent."""
        count = len(self._times)
        if count == 0:
            return 0
        index = [rr.TimeColumn(TIMELINE, duration=np.asarray(self._times, dtype=np.float64))]
        for path, column in zip(self.paths, self._values, strict=True):
            recording.send_columns(path, indexes=index,
                                   columns=rr.Scalars.columns(scalars=np.asarray(column)))
            column.clear()
        self._times.clear()
        self.sent += count
        return count


#: Half-span of the portrait's central difference, in tau: a one-sample
#: difference amplified sensor noise by sqrt(2)/h (2800x at h = 0.0005) and
#: drew the limit cycle as a smeared band. Over +-0.004 tau the noise is 16x
#: smaller at h = 0.0005 and a cycle at the flutter frequency loses
#: 1 - sinc(31.7 * 0.004) = 0.27 % of its dw/dtau amplitude.
DIFFERENCE_HALF_SPAN = 0.004


class PhasePortrait:
    """The last ``samples`` samples at the sensor, drawn as (w, dw/dtau).

    dw/dtau is the central difference over +-``DIFFERENCE_HALF_SPAN`` tau,
    taken over runs of consecutive steps only (a gap never makes a spike).
    """

    def __init__(self, samples: int):
        self.samples: deque[tuple[int, float, float]] = deque(maxlen=samples)

    def append(self, step: int, t: float, w: float) -> None:
        if is_finite_number(w) and is_finite_number(t):
            self.samples.append((step, t, w))

    def extend(self, steps: np.ndarray, times: np.ndarray, w: np.ndarray) -> None:
        good = np.isfinite(w) & np.isfinite(times)
        self.samples.extend(zip(steps[good].tolist(), times[good].tolist(),
                                w[good].tolist(), strict=True))

    def points(self) -> np.ndarray:
        """``[(w, dw/dtau), ...]`` of the window (fewer rows than samples: the ends)."""
        if len(self.samples) < 3:
            return np.empty((0, 2))
        steps, times, w = (np.asarray(c) for c in zip(*self.samples, strict=True))
        period = np.median(np.diff(times)) if len(times) > 1 else 0.0
        if not period > 0.0:
            return np.empty((0, 2))
        half = max(1, round(DIFFERENCE_HALF_SPAN / period))
        pieces = []
        for run in np.split(np.arange(len(steps)), np.flatnonzero(np.diff(steps) != 1) + 1):
            if len(run) > 2 * half:
                centre = run[half:-half]
                velocity = (w[centre + half] - w[centre - half]) / (
                    times[centre + half] - times[centre - half])
                pieces.append(np.column_stack((w[centre], velocity)))
        return np.concatenate(pieces) if pieces else np.empty((0, 2))

    def clear(self) -> None:
        self.samples.clear()
