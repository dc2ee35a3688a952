"""Counting what a recorder received and what it missed, per topic.

A DDS subscription that falls behind loses samples silently (its keep-last
history overwrites the oldest). The publisher numbers its samples
(``publication_sequence_number`` in rclpy's message info), so with a single
publisher on the topic a jump in that number is a count of lost messages. A
lower number than before is a restarted publisher, not a loss. The
publisher numbers from 1, so on a volatile topic (``from_start``) the first
sample seen also counts the ones before it: a recorder that subscribed after
the run began says what it missed. On a latched (transient-local) topic the
first sample only sets the baseline: the writer keeps its newest samples
for late joiners, and the ones it replaced before the recorder existed are
not the recording's losses. With several publishers the
numbers interleave and only the middleware's "message lost" events count.
"""
from __future__ import annotations

from dataclasses import dataclass

#: The sequence number a publisher gives its first sample (DDS counts from 1).
FIRST_SEQUENCE = 1


@dataclass
class TopicCounter:
    """Received and lost messages of one topic."""

    received: int = 0
    sequence_gaps: int = 0
    lost_events: int = 0
    single_publisher: bool = True
    from_start: bool = False
    _last_sequence: int | None = None

    def observe(self, sequence: int | None) -> None:
        """Count one received message with its publisher-side sequence number."""
        self.received += 1
        if not sequence:
            return
        last = self._last_sequence
        if last is None and self.from_start:
            last = FIRST_SEQUENCE - 1
        if self.single_publisher and last is not None and sequence > last + 1:
            self.sequence_gaps += sequence - last - 1
        self._last_sequence = sequence

    def lost(self, count: int) -> None:
        """Count messages the middleware reported as lost.

        Before the first message arrives nothing was recorded yet: what a latched
        topic's writer replaced while the subscription matched is not a loss.
        """
        if self.received:
            self.lost_events += int(count)

    @property
    def dropped(self) -> int:
        """Best estimate of the messages this topic lost."""
        return max(self.sequence_gaps, self.lost_events)
