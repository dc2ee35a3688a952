"""Fixtures of the fault tests: the node tests' ``probe`` (tests/nodes/node_probe.py)."""
from __future__ import annotations

import pytest
from nodes.node_probe import Probe


@pytest.fixture
def probe(ros_context):
    """A :class:`node_probe.Probe` on this test's ROS domain."""
    probe = Probe(ros_context)
    try:
        yield probe
    finally:
        probe.destroy()
