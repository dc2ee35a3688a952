"""Importing bifmorph_nodes.core loads no ROS (STYLE.md: the core is testable without a graph).

The static import rules of every layer are in ``test_layers.py``; this one imports the core
in a fresh interpreter and looks at what got loaded, through third-party modules too.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

CORE = Path(__file__).resolve().parents[1] / 'bifmorph_nodes' / 'bifmorph_nodes' / 'core'

#: Top-level modules the core must not import, directly or through others.
FORBIDDEN = ('rclpy', 'rosidl', 'bifmorph_msgs', 'std_msgs', 'builtin_interfaces',
             'rosgraph_msgs', 'rcl_interfaces', 'ament_index_python', 'rpyutils')


def is_forbidden(module: str) -> bool:
    top = module.split('.')[0]
    return any(top == name or top.startswith(name + '_') for name in FORBIDDEN)


def test_forbidden_name_matcher():
    assert is_forbidden('rclpy.node')
    assert is_forbidden('rosidl_runtime_py')
    assert is_forbidden('std_msgs.msg')
    assert not is_forbidden('numpy')
    assert not is_forbidden('scipy.linalg')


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
    expected = {'.'.join(('bifmorph_nodes', 'core', *p.relative_to(CORE).with_suffix('').parts))
                for p in CORE.rglob('*.py') if p.stem != '__init__'}
    assert expected <= set(report['imported'])
    loaded = [m for m in report['modules'] if is_forbidden(m)]
    assert not loaded, f'importing bifmorph_nodes.core loaded ROS modules: {loaded}'
