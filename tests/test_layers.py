"""The package's layers, as docs/DESIGN.md draws them: imports only run downwards.

``core`` (ROS-free numerics) <- ``ros`` / ``bag`` / ``views`` (ROS glue, bag files,
visualisation) <- ``nodes`` (thin adapters) <- ``tools`` / ``cli``. Read from the source with
``ast`` (every import, also the ones inside functions), so nothing is imported to check it.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "bifmorph_nodes" / "bifmorph_nodes"
#: What each folder of the package may import from the others.
ALLOWED = {
    "core": {"core"},
    "ros": {"core", "ros"},
    "bag": {"core", "bag"},
    "views": {"core", "views"},
    "nodes": {"core", "ros", "bag", "views", "nodes"},
    "tools": {"core", "ros", "bag", "views", "nodes", "tools"},
    "cli": {"core", "ros", "bag", "views", "nodes", "tools", "cli"},
}
#: Third-party roots that bring ROS, a recorder or a viewer: the core uses none of them.
ROS_AND_IO = {"rclpy", "bifmorph_msgs", "std_msgs", "builtin_interfaces", "rosgraph_msgs",
              "rcl_interfaces", "launch", "launch_ros", "ament_index_python", "rerun", "mcap",
              "mcap_ros2", "rosbags", "dask", "distributed"}


def _module_name(path: Path) -> list[str]:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    return parts[:-1] if parts[-1] == "__init__" else parts


def _imports(path: Path, source: str | None = None):
    """``(line, absolute module)`` of every import in ``path`` (or in ``source`` placed there)."""
    here = _module_name(path)
    package = here if path.name == "__init__.py" else here[:-1]
    text = path.read_text() if source is None else source
    for node in ast.walk(ast.parse(text, filename=str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0:
                yield node.lineno, node.module
                continue
            base = package[:len(package) - (node.level - 1)]
            if node.module:
                yield node.lineno, ".".join([*base, node.module])
            else:  # from . import x: x is a module of base
                for alias in node.names:
                    yield node.lineno, ".".join([*base, alias.name])


def _layer(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if parts[0] == "bifmorph_nodes" and len(parts) > 1 else None


SOURCES = sorted(p for p in PACKAGE.rglob("*.py") if "__pycache__" not in p.parts)


def test_every_folder_of_the_package_has_a_layer():
    folders = {p.relative_to(PACKAGE).parts[0] for p in SOURCES if len(
        p.relative_to(PACKAGE).parts) > 1}
    assert folders == set(ALLOWED), f"add {folders - set(ALLOWED)} to ALLOWED and DESIGN.md"
    loose = [p.name for p in SOURCES if p.parent == PACKAGE and p.name != "__init__.py"]
    assert not loose, f"modules outside every layer: {loose}"


def _violations(path: Path, source: str | None = None) -> list[str]:
    layer = path.relative_to(PACKAGE).parts[0]
    if layer not in ALLOWED:
        return []  # the package's own __init__
    wrong = []
    for line, module in _imports(path, source):
        target = _layer(module)
        if target is not None and target not in ALLOWED[layer]:
            wrong.append(f"line {line}: {layer} imports {module}")
        if layer == "core" and module.split(".")[0] in ROS_AND_IO:
            wrong.append(f"line {line}: the ROS-free core imports {module}")
    return wrong


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_imports_run_downwards(path):
    wrong = _violations(path)
    assert not wrong, "\n".join(wrong)


def test_the_checker_sees_every_kind_of_violation():
    """Relative, absolute and function-local imports upwards, and ROS in the core, are caught."""
    source = ("import rclpy\n"
              "from ...nodes.plant import main\n"
              "def f():\n"
              "    from bifmorph_nodes.tools import launcher\n"
              "from ..analysis import boundary\n")
    wrong = _violations(PACKAGE / "core" / "models" / "panel.py", source)
    assert wrong == ["line 1: the ROS-free core imports rclpy",
                     "line 2: core imports bifmorph_nodes.nodes.plant",
                     "line 4: core imports bifmorph_nodes.tools"]
    assert _violations(PACKAGE / "ros" / "wire.py", "from ..nodes import plant\n") == [
        "line 1: ros imports bifmorph_nodes.nodes"]
    assert _violations(PACKAGE / "nodes" / "plant.py", "from ..tools import session\n") == [
        "line 1: nodes imports bifmorph_nodes.tools"]
