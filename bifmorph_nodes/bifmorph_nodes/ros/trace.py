"""The plant's batched trace: consecutive answered samples, one message per batch.

Observers that draw the signal (the monitor) need every sample's values but
not a message each: DDS delivering 2000-5000 samples per second to a third
process cost the loop a quarter of its rate (issue 16). The plant appends
each answered sample here (three list appends) and publishes a
``SensorTrace`` every ``batch`` samples, after the loop's own messages.
"""
from __future__ import annotations

from bifmorph_msgs.msg import SensorTrace

from ..core.validation import require_int


class TraceBuffer:
    """Consecutive ``(w, w', force)`` rows of answered samples, cut into messages.

    Parameters
    ----------
    batch : int
        Samples per message (>= 1).
    period : float
        Control period h (the time of entry i is ``first_time + i h``).

    The publisher fills in the header stamp and ``sensor_location``.
    """

    def __init__(self, batch: int, period: float):
        self.batch = require_int("trace_batch", batch, minimum=1)
        self.period = period
        self._first: tuple[int, float] | None = None  # (step, time) of the first row
        self._rows: tuple[list[float], list[float], list[float]] = ([], [], [])

    def __len__(self) -> int:
        return len(self._rows[0])

    def add(self, step: int, time: float, displacement: float, slope: float,
            force: float) -> SensorTrace | None:
        """Append sample ``step``; returns the finished batch to publish, if any.

        A batch ends when it is full or when ``step`` does not follow the last
        row (a reset plant): the new row then starts the next batch.
        """
        finished = None
        if self._first is not None and step != self._first[0] + len(self):
            finished = self.take()
        if self._first is None:
            self._first = (step, time)
        for column, value in zip(self._rows, (displacement, slope, force), strict=True):
            column.append(value)
        if len(self) >= self.batch:
            finished = self.take()
        return finished

    def take(self) -> SensorTrace | None:
        """The rows so far as a message (None when empty); the buffer starts again."""
        if self._first is None:
            return None
        (step, time), self._first = self._first, None
        msg = SensorTrace(first_step=step, first_time=time, control_period=self.period)
        msg.displacement, msg.slope, msg.force = self._rows
        self._rows = ([], [], [])
        return msg
