"""Message definitions as rosbag2 stores them in an MCAP schema (``ros2msg``).

rosbag2 (``LocalMessageDefinitionSource``) writes the root type's ``.msg``
text, then every dependency once, depth first in sorted order, each as
``"\\n" + 80 "=" + "\\nMSG: pkg/Type\\n" + text``. The texts are read from the
installed ``share/<pkg>/msg/`` directories: generated Python classes do not
carry their definitions. The type description hash (RIHS01) comes from the
``.json`` file rosidl installs next to each ``.msg``.
"""
from __future__ import annotations

import json
import re
from functools import lru_cache
from pathlib import Path

from ..core.validation import BifmorphError

#: Field types of a .msg line ("pkg/Type" in "pkg/Type[] name"), as rosbag2 matches them.
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")

#: Built-in field types: no definition of their own.
_PRIMITIVES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring"})

#: Separator line between definitions in a ros2msg schema.
SEPARATOR = "=" * 80


class SchemaError(BifmorphError, LookupError):
    """A message definition could not be found in the installed packages."""


def split_type_name(type_name: str) -> tuple[str, str, str]:
    """Split ``pkg/msg/Type`` or ``pkg/Type`` into ``(pkg, "msg", Type)``.

    Raises
    ------
    SchemaError
        If the name has neither form.
    """
    parts = type_name.split("/")
    if len(parts) == 2:
        return parts[0], "msg", parts[1]
    if len(parts) == 3:
        return parts[0], parts[1], parts[2]
    raise SchemaError(f"type name must look like pkg/msg/Type, got {type_name!r}")


def _share_directory(package: str) -> Path:
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory
    try:
        return Path(get_package_share_directory(package))
    except PackageNotFoundError:
        raise SchemaError(
            f"package {package!r} is not installed (is the ROS environment sourced? "
            f"`source scripts/env.sh`)") from None


def _interface_file(type_name: str, suffix: str) -> Path:
    package, namespace, name = split_type_name(type_name)
    return _share_directory(package) / namespace / f"{name}{suffix}"


@lru_cache(maxsize=None)
def definition_text(type_name: str) -> str:
    """The ``.msg`` text of one type, exactly as installed."""
    path = _interface_file(type_name, ".msg")
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SchemaError(f"no definition of {type_name} at {path}") from None


def dependencies(text: str, package: str) -> list[str]:
    """Non-primitive field types of a ``.msg`` text as ``pkg/Type``, sorted."""
    found = set()
    for field_type in _FIELD_TYPE.findall(text):
        if field_type in _PRIMITIVES:
            continue
        found.add(field_type if "/" in field_type else f"{package}/{field_type}")
    return sorted(found)


@lru_cache(maxsize=None)
def full_definition(type_name: str) -> str:
    """The full ``ros2msg`` schema text of ``type_name`` (root text, then dependencies).

    Raises
    ------
    SchemaError
        If the type or one of its dependencies is not installed.
    """
    seen: set[str] = set()

    def expand(name: str) -> str:
        text = definition_text(name)
        result = text
        for dependency in dependencies(text, split_type_name(name)[0]):
            if dependency not in seen:
                seen.add(dependency)
                result += f"\n{SEPARATOR}\nMSG: {dependency}\n" + expand(dependency)
        return result

    return expand(type_name)


@lru_cache(maxsize=None)
def type_description_hash(type_name: str) -> str:
    """The type's RIHS01 hash from its installed ``.json``; ``""`` if there is none."""
    try:
        described = json.loads(_interface_file(type_name, ".json").read_text(encoding="utf-8"))
    except (FileNotFoundError, ValueError, SchemaError):
        return ""
    full_name = "/".join(split_type_name(type_name))
    for entry in described.get("type_hashes", []):
        if entry.get("type_name") == full_name:
            return entry.get("hash_string", "")
    return ""
