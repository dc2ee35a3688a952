"""A recorded ``DamageMap`` in a bag: decoded without rclpy and shown by ``bag analyze``."""
from __future__ import annotations

from rclpy.serialization import serialize_message

from bifmorph_nodes.bag.analysis import analyze_bag, format_analysis
from bifmorph_nodes.bag.reader import open_bag
from bifmorph_nodes.bag.writer import BagWriter
from bifmorph_nodes.core.identification.map_result import DamageMapResult, FoundDamage
from bifmorph_nodes.ros import topics
from bifmorph_nodes.ros.conversions import damage_map_to_msg, failed_damage_map_msg

RESULT = DamageMapResult(
    locations=(0.25, 0.5), levels=(0.1, 0.0), level_std=(0.004, 0.003),
    identifiable=(True, True), identifiable_level_std=0.01,
    damages=(FoundDamage(0.25, 0.036, 0.1, 0.004, (0.25,)),), damage_detected=True,
    stations=(0.25, 0.5), points_used=12, chi2=9.0, dof=10, fit_probability=0.53,
    selection=((0, 900.0), (1, 9.0)), low_confidence=False, residual=0.01,
    summary="1 damage(s) detected: level 0.100 at x = 0.250")


def _bag(directory, *maps):
    with BagWriter(directory) as writer:
        writer.add_topic(f"/{topics.DAMAGE_MAP}", "bifmorph_msgs/msg/DamageMap")
        for i, msg in enumerate(maps):
            ns = 1_700_000_000_000_000_000 + i
            writer.write(f"/{topics.DAMAGE_MAP}", serialize_message(msg), ns, ns)


def test_analyze_shows_the_latest_recorded_map(tmp_path):
    failed = failed_damage_map_msg("no Hopf point", scenario="q", points_used=4)
    _bag(tmp_path / "bag", failed, damage_map_to_msg(RESULT, scenario="q"))
    result = analyze_bag(open_bag(tmp_path / "bag"))
    shown = result.recorded_map
    assert not shown["failed"] and shown["points_used"] == 12 and shown["stations"] == [0.25, 0.5]
    assert shown["damages"] == [{"location": 0.25, "location_std": 0.036, "level": 0.1,
                                 "level_std": 0.004}]
    assert f"damage map recorded:  {RESULT.summary} (12 points)" in format_analysis(result)
    assert result.as_dict()["recorded_map"] == shown


def test_analyze_names_a_failed_map_and_a_bag_without_one(tmp_path):
    _bag(tmp_path / "failed", failed_damage_map_msg("no Hopf point", scenario="", points_used=4))
    assert "damage map recorded:  FAILED: no Hopf point" in format_analysis(
        analyze_bag(open_bag(tmp_path / "failed")))
    _bag(tmp_path / "none")
    result = analyze_bag(open_bag(tmp_path / "none"))
    assert result.recorded_map is None and "damage map" not in format_analysis(result)
