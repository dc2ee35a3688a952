"""Deterministic, fully populated messages of every recorded type, and the test talker.

``sample(type_name, index)`` fills every field of a message (nested messages,
sequences, strings, every number type) from ``index``, so a test can rebuild
exactly what a talker process published and compare serialized bytes. The
module is the talker process of the recorder tests too (:func:`main`): it
publishes ``count`` messages per type at ``rate`` messages/s per topic once
every publisher whose topic matches ``wait_for`` is matched, prints
``PUBLISHED`` and idles until SIGINT.
"""
from __future__ import annotations

import importlib
import re
from pathlib import Path

#: Every bifmorph_msgs message type plus the standard types the node set uses.
STANDARD_TYPES = ("rosgraph_msgs/msg/Clock", "std_msgs/msg/String",
                  "std_msgs/msg/Float64MultiArray", "std_msgs/msg/Bool")

_INTEGER_BITS = {"octet": 8, "uint8": 8, "int8": 8, "uint16": 16, "int16": 16,
                 "uint32": 32, "int32": 32, "uint64": 64, "int64": 64, "char": 8}


def bifmorph_types() -> tuple[str, ...]:
    from ament_index_python.packages import get_package_share_directory
    share = Path(get_package_share_directory("bifmorph_msgs")) / "msg"
    return tuple(f"bifmorph_msgs/msg/{p.stem}" for p in sorted(share.glob("*.msg")))


def all_types() -> tuple[str, ...]:
    return bifmorph_types() + STANDARD_TYPES


def message_class(type_name: str):
    package, namespace, name = type_name.split("/")
    return getattr(importlib.import_module(f"{package}.{namespace}"), name)


def topic_of(type_name: str) -> str:
    """Test topic for a type: ``/rt/<pkg>/<Type>`` (``/clock`` for Clock)."""
    if type_name == "rosgraph_msgs/msg/Clock":
        return "/clock"
    package, _, name = type_name.split("/")
    return f"/rt/{package}/{name.lower()}"


def _value(slot, index: int):
    from rosidl_parser.definition import (
        AbstractSequence,
        Array,
        BasicType,
        BoundedString,
        NamespacedType,
        UnboundedString,
    )

    if isinstance(slot, (AbstractSequence, Array)):
        size = slot.size if isinstance(slot, Array) else 1 + index % 3
        if getattr(slot, "maximum_size", None):
            size = min(size, slot.maximum_size)
        return [_value(slot.value_type, index + k) for k in range(size)]
    if isinstance(slot, NamespacedType):
        instance = message_class("/".join((*slot.namespaces, slot.name)))()
        return fill(instance, index)
    if isinstance(slot, (UnboundedString, BoundedString)):
        text = f"s{index}-\u00e9"
        return text[:slot.maximum_size] if isinstance(slot, BoundedString) else text
    if isinstance(slot, BasicType):
        kind = slot.typename
        if kind in ("float", "double"):
            return index * 0.5 + 0.25
        if kind == "boolean":
            return index % 2 == 1
        if kind == "octet":
            return bytes([index % 256])
        if kind in _INTEGER_BITS:
            return index % (2 ** (_INTEGER_BITS[kind] - (1 if kind.startswith("int") else 0)))
    raise TypeError(f"no sample value for {slot!r}")


def fill(message, index: int):
    """Set every field of ``message`` from ``index``; returns it."""
    fields = zip(message.get_fields_and_field_types(), message.SLOT_TYPES, strict=True)
    for position, (name, slot) in enumerate(fields):
        setattr(message, name, _value(slot, index + 3 * position + 1))
    return message


def sample(type_name: str, index: int):
    """The ``index``-th sample message of ``type_name``."""
    return fill(message_class(type_name)(), index)


def main() -> int:
    """The talker: ``--ros-args -p count:=N -p rate:=R -p types:="a,b"``."""
    import time

    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.node import Node
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    rclpy.init()
    node = Node("sample_talker")
    count = node.declare_parameter("count", 3).value
    rate = node.declare_parameter("rate", 100.0).value
    types = [t for t in node.declare_parameter("types", "").value.split(",") if t] or all_types()
    wait_for = re.compile(node.declare_parameter("wait_for", ".*").value)
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)
    publishers = {t: node.create_publisher(message_class(t), topic_of(t), qos) for t in types}
    payloads = {t: [sample(t, i) for i in range(min(count, 50))] for t in types}
    try:
        while any(p.get_subscription_count() == 0 for t, p in publishers.items()
                  if wait_for.fullmatch(topic_of(t))):
            time.sleep(0.01)
        print("MATCHED", flush=True)
        start = time.monotonic()
        for i in range(count):
            due = start + i / rate
            delay = due - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            for type_name, publisher in publishers.items():
                messages = payloads[type_name]
                publisher.publish(sample(type_name, i) if i >= len(messages) else messages[i])
        print(f"PUBLISHED {count} x {len(types)} in {time.monotonic() - start:.3f} s",
              flush=True)
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
