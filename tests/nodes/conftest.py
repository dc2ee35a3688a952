"""Fixtures of the node tests: the ``probe`` node (see :mod:`.node_probe`)."""
from __future__ import annotations

import pytest

from .node_probe import Probe


@pytest.fixture
def probe(ros_context):
    """A :class:`node_probe.Probe` on this test's ROS domain."""
    probe = Probe(ros_context)
    try:
        yield probe
    finally:
        probe.destroy()
