"""Every range a node's parameter descriptor advertises is accepted at both of its ends.

``ros2 param describe`` shows the descriptor's range; a set at its ends must
not be refused by the node's own validation (it was: ``displacement_limit``
advertised 0.0 and refused it as outside (0, inf]). The nodes are built in
this process (no spinning needed: ``set_parameters`` runs the validation).
"""
from __future__ import annotations

import math

import pytest
from rcl_interfaces.msg import ParameterType
from rclpy.parameter import Parameter

from bifmorph_nodes.nodes.controller import ControllerNode
from bifmorph_nodes.nodes.scheduler import SchedulerNode


def range_ends(node):
    """``(name, value)`` for both finite ends of every writable ranged parameter."""
    for name in sorted(node._parameters):
        descriptor = node.describe_parameter(name)
        if descriptor.read_only:
            continue
        ranges = list(descriptor.floating_point_range) or list(descriptor.integer_range)
        for r in ranges:
            for value in (r.from_value, r.to_value):
                if descriptor.type == ParameterType.PARAMETER_DOUBLE and not math.isfinite(
                        value):
                    continue
                yield name, value


@pytest.mark.parametrize("node_class", [ControllerNode, SchedulerNode])
def test_the_ends_of_every_advertised_range_are_accepted(ros_context, node_class):
    node = node_class()
    try:
        ends = list(range_ends(node))
        assert ends
        for name, value in ends:
            default = node.get_parameter(name).value
            result = node.set_parameters([Parameter(name, value=value)])[0]
            assert result.successful, (name, value, result.reason)
            assert node.set_parameters([Parameter(name, value=default)])[0].successful
    finally:
        node.destroy_node()


def test_an_end_the_validation_excludes_is_said_in_words_not_advertised(ros_context):
    node = ControllerNode()
    try:
        # displacement_limit lies in (0, inf]: no closed ROS range, the interval in words,
        # and a set at 0 gets the core's message
        descriptor = node.describe_parameter("displacement_limit")
        assert not descriptor.floating_point_range
        assert "in (0, inf]" in descriptor.additional_constraints
        refused = node.set_parameters([Parameter("displacement_limit", value=0.0)])[0]
        assert not refused.successful
        assert refused.reason == "displacement_limit must lie in (0, inf], got 0"
        # cubic_output in {0, 1}: both ends allowed, and advertised
        (outputs,) = node.describe_parameter("cubic_output").integer_range
        assert (outputs.from_value, outputs.to_value) == (0, 1)
    finally:
        node.destroy_node()
