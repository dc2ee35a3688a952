"""The NodeProcess helper and the node_process fixture, tested on throwaway scripts.

The scripts are tiny rclpy nodes written into ``tmp_path``, so the fixture that
every node's tests use is itself tested before any bifmorph node exists.
"""

from __future__ import annotations

import math
import os
import stat
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from bifmorph_nodes.tools.testing import (
    NodeProcess,
    NodeProcessError,
    format_parameter_value,
    resolve_executable,
    ros_arguments,
)

TALKER = '''
import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from std_msgs.msg import String
from std_srvs.srv import Trigger


class Talker(Node):
    def __init__(self):
        super().__init__('probe_talker')
        self.declare_parameter('greeting', 'hello')
        self.declare_parameter('rate', 10.0)
        self.declare_parameter('count', 1)
        self.declare_parameter('verbose', False)
        self.declare_parameter('gains', [0.0])
        names = ['greeting', 'rate', 'count', 'verbose', 'gains']
        values = {n: self.get_parameter(n).value for n in names}
        print('PARAMS', repr(values), flush=True)
        self.publisher = self.create_publisher(String, 'chatter', 10)
        self.subscription = self.create_subscription(String, 'cmd', lambda m: None, 10)
        self.service = self.create_service(Trigger, 'ping', self.on_ping)

    def on_ping(self, request, response):
        response.success = True
        return response


def main():
    # The node is built inside the try: it is on the graph (and may be sent
    # SIGINT) before its constructor returns.
    node = None
    try:
        rclpy.init()
        node = Talker()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    print('CLEAN EXIT', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
'''

STUBBORN = '''
import signal
import time

import rclpy
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

# Ignore SIGINT before the node shows up on the graph, and keep rclpy's handler out.
signal.signal(signal.SIGINT, signal.SIG_IGN)
rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
node = Node('stubborn')
while True:
    time.sleep(0.05)
'''

CRASHER = '''
import sys
print('about to fail', flush=True)
sys.exit(3)
'''


def write_script(tmp_path: Path, name: str, body: str) -> Path:
    """Write an executable Python script run by this interpreter (as console scripts are)."""
    path = tmp_path / name
    path.write_text(f'#!{sys.executable}\n' + textwrap.dedent(body))
    path.chmod(path.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
    return path


# -- pure helpers -------------------------------------------------------------------

@pytest.mark.parametrize(
    ('value', 'expected'),
    [
        (True, 'true'),
        (False, 'false'),
        (3, '3'),
        (np.int64(-4), '-4'),
        (0.25, '0.25'),
        (np.float64(1e-3), '0.001'),
        (math.nan, '.nan'),
        (-math.inf, '-.inf'),
        ('plain', '"plain"'),
        ('1.5', '"1.5"'),
        ([0.5, 1.0], '[0.5, 1.0]'),
        (('a', 'b'), '["a", "b"]'),
    ],
)
def test_format_parameter_value(value, expected):
    assert format_parameter_value('p', value) == expected


def test_format_parameter_value_rejects_what_ros_cannot_hold():
    with pytest.raises(ValueError, match="parameter 'gains': an empty list"):
        format_parameter_value('gains', [])
    with pytest.raises(ValueError, match="parameter 'm' must be a bool, int, float, str"):
        format_parameter_value('m', {'a': 1})


def test_ros_arguments_order_file_then_params_then_remap(tmp_path):
    params_file = tmp_path / 'p.yaml'
    assert ros_arguments(params={'a': 1.0, 'on': True}, params_file=params_file,
                         node_name='plant2') == [
        '--ros-args', '--params-file', str(params_file),
        '-p', 'a:=1.0', '-p', 'on:=true', '-r', '__node:=plant2']
    assert ros_arguments() == []


def test_resolve_executable_names_the_install_dir_when_missing():
    with pytest.raises(NodeProcessError, match='not found on PATH.*lib/bifmorph_nodes'):
        resolve_executable('bifmorph-no-such-node', path=os.defpath)


def test_domain_id_is_validated():
    with pytest.raises(ValueError, match=r'domain_id must lie in \[0, 101\], got 150'):
        NodeProcess('x', domain_id=150)


# -- processes -------------------------------------------------------------------------

def test_node_shows_up_with_endpoints_and_exits_cleanly_on_sigint(
        node_process, tmp_path, ros_domain_id):
    talker = node_process(
        write_script(tmp_path, 'talker', TALKER),
        params={'greeting': '1.5', 'rate': 2.5, 'count': 7, 'verbose': True,
                'gains': [1.0, -2.0]})
    assert talker.domain_id == ros_domain_id
    talker.wait_for_graph('probe_talker', publishers=['/chatter'], subscribers=['cmd'],
                          services=['/ping'], timeout=20.0)
    assert ("PARAMS {'greeting': '1.5', 'rate': 2.5, 'count': 7, 'verbose': True, "
            "'gains': [1.0, -2.0]}") in talker.log()
    started = time.monotonic()
    assert talker.interrupt(timeout=2.0) == 0
    assert time.monotonic() - started < 2.0
    assert 'CLEAN EXIT' in talker.log()
    assert not talker.running


def test_params_file_is_passed(node_process, tmp_path):
    params_file = tmp_path / 'talker.yaml'
    params_file.write_text('probe_talker:\n  ros__parameters:\n    greeting: from-file\n'
                           '    rate: 4.0\n')
    talker = node_process(write_script(tmp_path, 'talker', TALKER), params_file=params_file,
                          params={'rate': 5.0})
    talker.wait_for_graph('probe_talker', publishers=['chatter'], timeout=20.0)
    assert "'greeting': 'from-file', 'rate': 5.0" in talker.log()


def test_wait_for_graph_names_what_is_missing(node_process, tmp_path):
    talker = node_process(write_script(tmp_path, 'talker', TALKER))
    # seen first with a generous timeout (discovery is slow on a loaded machine), so the short
    # wait below can only fail on the publisher that is never there
    talker.wait_for_graph('probe_talker', publishers=['/chatter'], timeout=20.0)
    with pytest.raises(NodeProcessError) as raised:
        talker.wait_for_graph('probe_talker', publishers=['/chatter', '/not_published'],
                              timeout=3.0)
    message = str(raised.value)
    assert "missing publishers ['/not_published']" in message
    assert 'PARAMS' in raised.value.log


def test_other_domain_does_not_see_the_node(node_process, tmp_path, ros_context,
                                            ros_domain_id):
    import rclpy

    other_domain = ros_domain_id % 100 + 1
    talker = node_process(write_script(tmp_path, 'talker', TALKER), domain_id=other_domain)
    talker.wait_for_graph('probe_talker', timeout=20.0)  # visible on its own domain
    watcher = rclpy.create_node('watcher')  # on ros_domain_id
    try:
        deadline = time.monotonic() + 1.0
        while time.monotonic() < deadline:
            assert ('probe_talker', '/') not in watcher.get_node_names_and_namespaces()
            time.sleep(0.05)
    finally:
        watcher.destroy_node()


def test_process_that_exits_early_fails_fast_with_its_log(node_process, tmp_path):
    crasher = node_process(write_script(tmp_path, 'crasher', CRASHER))
    started = time.monotonic()
    with pytest.raises(NodeProcessError, match='exited with code 3') as raised:
        crasher.wait_for_graph('crasher', timeout=20.0)
    assert time.monotonic() - started < 10.0
    assert 'about to fail' in raised.value.log
    assert crasher.interrupt() == 3


def test_wait_for_log_returns_the_match_and_fails_fast_on_exit(node_process, tmp_path):
    crasher = node_process(write_script(tmp_path, 'crasher', CRASHER))
    assert crasher.wait_for_log(r'about to (\w+)', timeout=20.0).group(1) == 'fail'
    started = time.monotonic()
    with pytest.raises(NodeProcessError, match=r"exited \(3\) before logging 'never'"):
        crasher.wait_for_log('never', timeout=20.0)
    assert time.monotonic() - started < 10.0


def test_wait_for_log_times_out_naming_the_pattern(node_process, tmp_path):
    stubborn = node_process(write_script(tmp_path, 'stubborn', STUBBORN))
    with pytest.raises(NodeProcessError, match=r"logged no 'never' within 0.3 s"):
        stubborn.wait_for_log('never', timeout=0.3)
    stubborn.kill()


def test_interrupt_raises_and_kills_when_sigint_is_ignored(node_process, tmp_path):
    stubborn = node_process(write_script(tmp_path, 'stubborn', STUBBORN))
    stubborn.wait_for_graph('stubborn', timeout=20.0)
    with pytest.raises(NodeProcessError, match=r'did not exit within 0.5 s of SIGINT'):
        stubborn.interrupt(timeout=0.5)
    assert not stubborn.running
    assert stubborn.returncode == -9


def test_context_manager_stops_the_process(tmp_path, ros_domain_id):
    with NodeProcess(write_script(tmp_path, 'talker', TALKER),
                     log_path=tmp_path / 'cm.log') as talker:
        # its last service up: the constructor has returned (a SIGINT while rclpy builds the
        # parameter services shuts the context under it: RCLError, exit 1, seen once)
        talker.wait_for_graph('probe_talker', services=['/ping'], timeout=20.0)
        pid = talker.pid
    assert not talker.running
    assert talker.returncode == 0
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)


def test_ros_context_fixture_is_on_the_test_domain(ros_context, ros_domain_id):
    assert ros_context.ok()
    assert ros_context.get_domain_id() == ros_domain_id
