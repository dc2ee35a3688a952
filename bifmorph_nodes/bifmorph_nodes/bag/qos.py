"""QoS profiles in the form rosbag2 (metadata version 9, Jazzy) stores them.

A profile is a dict with the keys rosbag2 writes, policies as the strings of
``rmw_qos_*_policy_to_str`` and durations as ``{sec, nsec}``::

    - history: keep_last
      depth: 10
      reliability: reliable
      durability: transient_local
      deadline: {sec: 9223372036, nsec: 854775807}
      ...

The channel metadata ``offered_qos_profiles`` holds a YAML dump of the list
of such dicts, one per publisher; ``metadata.yaml`` holds the same list
inline. Conversions from and to rclpy's ``QoSProfile`` are in
:mod:`bifmorph_nodes.bag.ros_qos` (the nodes' side).
"""
from __future__ import annotations

import yaml

#: Key order of one profile, as rosbag2's encoder writes it.
PROFILE_KEYS = ("history", "depth", "reliability", "durability", "deadline", "lifespan",
                "liveliness", "liveliness_lease_duration", "avoid_ros_namespace_conventions")

#: The duration rmw reports for "infinite" (RMW_DURATION_INFINITE as sec/nsec).
INFINITE_DURATION = {"sec": 9223372036, "nsec": 854775807}


def duration_dict(nanoseconds: int) -> dict:
    """``{sec, nsec}`` of a duration in nanoseconds."""
    nanoseconds = int(nanoseconds)
    return {"sec": nanoseconds // 1_000_000_000, "nsec": nanoseconds % 1_000_000_000}


def dump_profiles(profiles: list[dict]) -> str:
    """The ``offered_qos_profiles`` channel-metadata text of a list of profiles."""
    ordered = [{key: profile[key] for key in PROFILE_KEYS if key in profile}
               for profile in profiles]
    return yaml.safe_dump(ordered, sort_keys=False, default_flow_style=False) if ordered else ""


def load_profiles(text) -> list[dict]:
    """Profiles from channel metadata text or a metadata.yaml value; ``[]`` if none.

    Accepts the Jazzy list, the Humble string form (integers for policies,
    mapped to the Jazzy strings) and an empty string.
    """
    if isinstance(text, str):
        text = yaml.safe_load(text) if text.strip() else []
    if not isinstance(text, list):
        return []
    return [_jazzy_profile(profile) for profile in text if isinstance(profile, dict)]


#: Humble (metadata version <= 8) stored policies as rmw enum integers.
_HUMBLE_ENUMS = {
    "history": ("system_default", "keep_last", "keep_all", "unknown"),
    "reliability": ("system_default", "reliable", "best_effort", "unknown", "best_available"),
    "durability": ("system_default", "transient_local", "volatile", "unknown",
                   "best_available"),
    "liveliness": ("system_default", "automatic", "", "manual_by_topic", "unknown",
                   "best_available"),
}


def _jazzy_profile(profile: dict) -> dict:
    converted = dict(profile)
    for key, names in _HUMBLE_ENUMS.items():
        value = converted.get(key)
        if isinstance(value, int) and 0 <= value < len(names):
            converted[key] = names[value]
    return converted


def describe_profile(profile: dict) -> str:
    """One-line summary, e.g. ``"reliable, transient_local, keep_last 10"``."""
    history = profile.get("history", "unknown")
    depth = profile.get("depth", 0)
    history_text = f"{history} {depth}" if history == "keep_last" and depth else history
    return (f"{profile.get('reliability', 'unknown')}, "
            f"{profile.get('durability', 'unknown')}, {history_text}")
