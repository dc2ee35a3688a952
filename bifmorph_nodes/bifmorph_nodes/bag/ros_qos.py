"""rclpy ``QoSProfile`` <-> rosbag2 profile dicts (:mod:`bifmorph_nodes.bag.qos`).

The only module of :mod:`bifmorph_nodes.bag` that imports rclpy; the
recorder and replay nodes use it, the offline tools never do.
"""
from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from .qos import duration_dict


def profile_to_dict(profile: QoSProfile) -> dict:
    """The rosbag2 dict of an rclpy profile (e.g. a publisher's offered QoS)."""
    return {
        "history": profile.history.name.lower(),
        "depth": int(profile.depth),
        "reliability": profile.reliability.name.lower(),
        "durability": profile.durability.name.lower(),
        "deadline": duration_dict(profile.deadline.nanoseconds),
        "lifespan": duration_dict(profile.lifespan.nanoseconds),
        "liveliness": profile.liveliness.name.lower(),
        "liveliness_lease_duration": duration_dict(
            profile.liveliness_lease_duration.nanoseconds),
        "avoid_ros_namespace_conventions": bool(profile.avoid_ros_namespace_conventions),
    }


def request_for_offers(offers: list[QoSProfile], depth: int) -> QoSProfile:
    """A subscription profile that matches every offer (rosbag2's ``adapt_request_to_offers``).

    Reliable only if every publisher offers reliable, transient-local only if
    every publisher offers it (then the latched samples are recorded too);
    ``depth`` is the subscription's own queue, deep enough never to overflow.
    """
    reliable = bool(offers) and all(
        offer.reliability == ReliabilityPolicy.RELIABLE for offer in offers)
    latched = bool(offers) and all(
        offer.durability == DurabilityPolicy.TRANSIENT_LOCAL for offer in offers)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                    else DurabilityPolicy.VOLATILE))


def offer_from_recorded(profiles: list[dict], depth: int) -> QoSProfile:
    """The profile to publish a recorded topic with (rosbag2's ``adapt_offer_to_recorded_offers``).

    Reliability and durability of the recorded publishers when they agree,
    else rosbag2's default (reliable, volatile); history keep-last ``depth``.
    """
    reliability = ReliabilityPolicy.RELIABLE
    durability = DurabilityPolicy.VOLATILE
    pairs = {(p.get("reliability"), p.get("durability")) for p in profiles}
    if len(pairs) == 1:
        recorded_reliability, recorded_durability = pairs.pop()
        if recorded_reliability == "best_effort":
            reliability = ReliabilityPolicy.BEST_EFFORT
        if recorded_durability == "transient_local":
            durability = DurabilityPolicy.TRANSIENT_LOCAL
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=reliability, durability=durability)
