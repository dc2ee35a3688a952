"""Counting what a recorder received and what it missed, per topic.

A DDS subscription that falls behind loses samples silently (its keep-last
history overwrites the oldest). The publisher numbers its samples
(``publication_sequence_number`` in rclpy's message info), so with a single
publisher on the topic a jump in that number is a count of lost messages. A
lower number than before is a restarted publisher, not a loss; the first
sample seen only sets the baseline (latched samples of a topic that existed
before the recorder are not losses either). With several publishers the
numbers interleave and only the middleware's "message lost" events count.
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass
class TopicCounter:
    """Received and lost messages of one topic."""

    received: int = 0
    sequence_gaps: int = 0
    lost_events: int = 0
    single_publisher: bool = True
    _last_sequence: int | None = None

    def observe(self, sequence: int | None) -> None:
        """Count one received message with its publisher-side sequence number."""
        self.received += 1
        if not sequence:
            return
        last = self._last_sequence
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
