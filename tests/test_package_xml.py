"""package.xml declares every package bifmorph_nodes imports (so rosdep installs them).

Every top-level import of the package's code and launch file (an ast scan)
that is neither the standard library nor the package itself must map, in
the table below, to a dependency that package.xml declares.
"""
from __future__ import annotations

import ast
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "bifmorph_nodes"
#: Import name -> the key package.xml declares for it: a ROS package name, a
#: rosdep key of ros/rosdistro's rosdep/python.yaml, or, where rosdistro has
#: none, the pip form rosdep understands (``python3-<pip name>-pip``).
IMPORT_KEYS = {
    # ROS packages
    "rclpy": "rclpy", "rcl_interfaces": "rcl_interfaces", "std_msgs": "std_msgs",
    "rosgraph_msgs": "rosgraph_msgs", "builtin_interfaces": "builtin_interfaces",
    "bifmorph_msgs": "bifmorph_msgs", "ament_index_python": "ament_index_python",
    "launch": "launch", "launch_ros": "launch_ros",
    # rosdistro keys
    "numpy": "python3-numpy", "scipy": "python3-scipy", "numba": "python3-numba",
    "matplotlib": "python3-matplotlib", "yaml": "python3-yaml", "psutil": "python3-psutil",
    "mcap_ros2": "mcap-ros2-support",
    # Debian package names (bifmorph campaign)
    "dask": "python3-dask", "distributed": "python3-distributed", "tqdm": "python3-tqdm",
    "threadpoolctl": "python3-threadpoolctl",
    # no rosdistro key: pip form
    "mcap": "python3-mcap-pip", "rerun": "python3-rerun-sdk-pip",
}
#: Imports that are not dependencies at run time.
NOT_DEPENDENCIES = {
    "bifmorph_nodes",  # the package itself (the launch file imports it)
    "setuptools",      # setup.py: the build (ament_python), not the installed package
}


def third_party_imports() -> dict[str, set[str]]:
    """Top-level module -> files of the package importing it (absolute imports only)."""
    found: dict[str, set[str]] = {}
    for path in PACKAGE.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                top = name.partition(".")[0]
                if top not in sys.stdlib_module_names and top not in NOT_DEPENDENCIES:
                    found.setdefault(top, set()).add(str(path.relative_to(PACKAGE)))
    return found


def declared_dependencies() -> set[str]:
    root = ET.parse(PACKAGE / "package.xml").getroot()
    tags = ("depend", "exec_depend", "build_export_depend")
    return {element.text.strip() for tag in tags for element in root.iter(tag)}


def test_the_scan_sees_the_launch_files_imports():
    imports = third_party_imports()
    assert {"launch", "launch_ros", "rclpy", "numpy"} <= set(imports)
    assert "launch/bifmorph.launch.py" in imports["launch_ros"]


def test_every_third_party_import_is_declared():
    declared = declared_dependencies()
    unmapped = {name: files for name, files in third_party_imports().items()
                if name not in IMPORT_KEYS}
    assert not unmapped, f"imports with no dependency key in IMPORT_KEYS: {unmapped}"
    missing = {IMPORT_KEYS[name]: sorted(files) for name, files in third_party_imports().items()
               if IMPORT_KEYS[name] not in declared}
    assert not missing, f"package.xml does not declare: {missing}"
