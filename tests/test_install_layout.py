"""The colcon install in ros_ws/install has the layout `ros2 run` and `ros2 launch` need."""

from __future__ import annotations

import ast
import os
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
NODES_SRC = REPO_ROOT / 'bifmorph_nodes'
INSTALL = REPO_ROOT / 'ros_ws' / 'install'
NODES_PREFIX = INSTALL / 'bifmorph_nodes'
MSGS_PREFIX = INSTALL / 'bifmorph_msgs'


def console_scripts() -> list[tuple[str, str]]:
    """(name, 'module:function') of every entry in setup.py's CONSOLE_SCRIPTS list."""
    tree = ast.parse((NODES_SRC / 'setup.py').read_text())
    for node in ast.walk(tree):
        if (isinstance(node, ast.Assign)
                and any(isinstance(t, ast.Name) and t.id == 'CONSOLE_SCRIPTS'
                        for t in node.targets)):
            entries = ast.literal_eval(node.value)
            break
    else:
        raise AssertionError('setup.py has no CONSOLE_SCRIPTS list')
    scripts = []
    for entry in entries:
        name, _, target = (part.strip() for part in entry.partition('='))
        scripts.append((name, target))
    return scripts


def test_setup_py_declares_console_scripts_from_one_list():
    scripts = console_scripts()
    assert ('bifmorph', 'bifmorph_nodes.cli:main') in scripts
    names = [name for name, _ in scripts]
    assert len(names) == len(set(names)), f'duplicate console scripts: {names}'


@pytest.mark.parametrize(('prefix', 'package'),
                         [(NODES_PREFIX, 'bifmorph_nodes'), (MSGS_PREFIX, 'bifmorph_msgs')])
def test_ament_index_marker_and_package_xml(prefix, package):
    assert (prefix / 'share/ament_index/resource_index/packages' / package).is_file()
    package_xml = prefix / 'share' / package / 'package.xml'
    assert ET.parse(package_xml).getroot().findtext('name') == package


def test_ament_index_finds_both_packages():
    from ament_index_python.packages import get_package_prefix, get_package_share_directory

    assert Path(get_package_prefix('bifmorph_nodes')).resolve() == NODES_PREFIX.resolve()
    assert Path(get_package_share_directory('bifmorph_msgs')).resolve() == (
        MSGS_PREFIX / 'share' / 'bifmorph_msgs').resolve()


def test_interfaces_are_registered_and_definitions_installed():
    index = MSGS_PREFIX / 'share/ament_index/resource_index/rosidl_interfaces/bifmorph_msgs'
    registered = set(index.read_text().split())
    for kind in ('msg', 'srv'):
        for source in (REPO_ROOT / 'bifmorph_msgs' / kind).glob(f'*.{kind}'):
            assert f'{kind}/{source.name}' in registered
            # Recorders read the definition text from here (NOTES.md, MCAP schemas).
            assert (MSGS_PREFIX / 'share/bifmorph_msgs' / kind / source.name).is_file()


@pytest.mark.parametrize(('name', 'target'), console_scripts())
def test_console_script_is_installed_executable(name, target):
    path = NODES_PREFIX / 'lib' / 'bifmorph_nodes' / name
    assert path.is_file(), f'{name} is not installed in {path.parent} (rebuild: make setup)'
    assert os.access(path, os.X_OK), f'{path} has no execute bit'
    assert target in path.read_text() or name in path.read_text()


@pytest.mark.parametrize(('name', 'target'), console_scripts())
def test_console_script_target_exists(name, target):
    import importlib

    module_name, _, function = target.partition(':')
    module = importlib.import_module(module_name)
    assert callable(getattr(module, function)), f'{target} (console script {name})'


@pytest.mark.parametrize(('folder', 'pattern'), [('launch', '*.py'), ('config', '*.yaml')])
def test_launch_and_config_files_are_installed(folder, pattern):
    sources = {p.name for p in (NODES_SRC / folder).glob(pattern)}
    installed_dir = NODES_PREFIX / 'share' / 'bifmorph_nodes' / folder
    installed = {p.name for p in installed_dir.glob(pattern)}
    assert installed == sources, f'rebuild with make setup: {installed_dir}'


def test_python_package_is_the_source_tree_with_core():
    """--symlink-install: the importable package is this checkout's, core included."""
    import bifmorph_nodes
    import bifmorph_nodes.core

    assert Path(bifmorph_nodes.__file__).resolve().parent == (NODES_SRC / 'bifmorph_nodes')
    assert Path(bifmorph_nodes.core.__file__).resolve().parent == (
        NODES_SRC / 'bifmorph_nodes' / 'core')
    sources = (REPO_ROOT / 'ros_ws/build/bifmorph_nodes/bifmorph_nodes.egg-info/SOURCES.txt')
    assert 'bifmorph_nodes/core/__init__.py' in sources.read_text().split()
