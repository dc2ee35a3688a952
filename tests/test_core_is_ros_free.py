"""bifmorph_nodes.core never imports ROS (STYLE.md: the core is testable without a graph)."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

CORE = Path(__file__).resolve().parents[1] / 'bifmorph_nodes' / 'bifmorph_nodes' / 'core'

#: Top-level modules the core must not import, directly or through others.
FORBIDDEN = ('rclpy', 'rosidl', 'bifmorph_msgs', 'std_msgs', 'builtin_interfaces',
             'rosgraph_msgs', 'rcl_interfaces', 'ament_index_python', 'rpyutils')


def is_forbidden(module: str) -> bool:
    top = module.split('.')[0]
    return any(top == name or top.startswith(name + '_') for name in FORBIDDEN)


def imported_modules(path: Path) -> list[tuple[int, str]]:
    """(line, module) for every absolute import in the file; relative ones leaving
    core (``from .. import x``) are reported as ``bifmorph_nodes.x``."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0:
                found.append((node.lineno, node.module or ''))
            elif node.level >= 2:
                base = 'bifmorph_nodes' + (f'.{node.module}' if node.module else '')
                found += [(node.lineno, f'{base}.{alias.name}') for alias in node.names]
    return found


def test_forbidden_name_matcher():
    assert is_forbidden('rclpy.node')
    assert is_forbidden('rosidl_runtime_py')
    assert is_forbidden('std_msgs.msg')
    assert not is_forbidden('numpy')
    assert not is_forbidden('scipy.linalg')


@pytest.mark.parametrize('path', sorted(CORE.rglob('*.py')), ids=lambda p: p.name)
def test_core_module_imports_no_ros(path):
    bad = [(line, module) for line, module in imported_modules(path)
           if is_forbidden(module) or module.startswith('bifmorph_nodes.')
           and not module.startswith('bifmorph_nodes.core')]
    assert not bad, f'{path.name} imports ROS or non-core modules: {bad}'


def test_importing_all_of_core_loads_no_ros():
    """Import bifmorph_nodes.core and every submodule in a fresh interpreter."""
    script = '''
import importlib, json, pkgutil, sys
import bifmorph_nodes.core as core
names = [m.name for m in pkgutil.walk_packages(core.__path__, 'bifmorph_nodes.core.')]
for name in names:
    importlib.import_module(name)
print(json.dumps({'imported': names, 'modules': sorted(sys.modules)}))
'''
    result = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                            timeout=120, check=False)
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout.strip().splitlines()[-1])
    expected = {f'bifmorph_nodes.core.{p.stem}' for p in CORE.glob('*.py')
                if p.stem != '__init__'}
    assert expected <= set(report['imported'])
    loaded = [m for m in report['modules'] if is_forbidden(m)]
    assert not loaded, f'importing bifmorph_nodes.core loaded ROS modules: {loaded}'
