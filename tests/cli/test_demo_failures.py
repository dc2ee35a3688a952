"""The demo stops waiting for a failed estimate, and says why (issue 14, item 5).

The estimates arrive as the session records them (``message_fields`` of each
``DamageEstimate``), without a ROS graph.
"""
from __future__ import annotations

from bifmorph_msgs.msg import DamageEstimate
from bifmorph_nodes.ros.conversions import failed_estimate_msg
from bifmorph_nodes.tools.session import SessionResult, message_fields

REASON = "the loop h = 0.002 is refused: its first instability is not the flutter mode"


def test_a_failed_estimate_answers_the_last_point_and_names_its_reason():
    result = SessionResult(scenario="mid10", points=[{"b": -2.0}, {"b": 2.0}])
    assert not result.answered               # the detector has not answered: keep waiting
    result.estimates["model-based"] = message_fields(
        failed_estimate_msg("model-based", REASON, scenario="mid10", points_used=2))
    assert result.answered                   # ... a failure is an answer: stop waiting
    assert result.failed_estimates == {"model-based": REASON}
    assert result.to_dict()["estimates"]["model-based"]["status"] == \
        DamageEstimate.STATUS_FAILED


def test_an_estimate_after_a_failure_clears_it():
    result = SessionResult(scenario="mid10", points=[{"b": -2.0}])
    result.estimates["model-based"] = message_fields(
        failed_estimate_msg("model-based", REASON, scenario="mid10", points_used=1))
    result.estimates["model-based"] = message_fields(DamageEstimate(points_used=1))
    assert result.answered and result.failed_estimates == {}
