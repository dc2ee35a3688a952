"""Shared fixtures: ROS isolation per test, an rclpy context, node processes.

Every test runs on its own ``ROS_DOMAIN_ID`` (held with a lock file in the
temporary directory for the test's duration, so concurrent pytest runs on
this machine never share a domain) with discovery limited to localhost.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import pytest

from bifmorph_nodes.tools.testing import NodeProcess, acquire_domain

REPO_ROOT = Path(__file__).resolve().parents[1]
INSTALL_PREFIX = REPO_ROOT / 'ros_ws' / 'install'



def pytest_configure(config: pytest.Config) -> None:
    # Keep ROS log files out of ~/.ros for the whole session.
    os.environ.setdefault('ROS_LOG_DIR', tempfile.mkdtemp(prefix='bifmorph-ros-log-'))


@pytest.fixture(autouse=True)
def ros_domain_id(monkeypatch: pytest.MonkeyPatch) -> int:
    """This test's own ROS_DOMAIN_ID (also exported), with localhost-only discovery."""
    domain_id, fd = acquire_domain()
    monkeypatch.setenv('ROS_DOMAIN_ID', str(domain_id))
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    try:
        yield domain_id
    finally:
        os.close(fd)  # releases the lock


@pytest.fixture(scope='session')
def ros_domain_pool():
    """Factory for tests that run several graphs at once: ``ros_domain_pool(3)``.

    Returns that many free domain ids, held (locked) until the session ends.
    """
    held: list[int] = []

    def acquire(count: int) -> list[int]:
        ids = []
        for _ in range(count):
            domain_id, fd = acquire_domain()
            held.append(fd)
            ids.append(domain_id)
        return ids

    try:
        yield acquire
    finally:
        for fd in held:
            os.close(fd)


@pytest.fixture
def ros_context(ros_domain_id: int):
    """rclpy's default context, initialised on this test's domain; shut down afterwards.

    Nodes created without an explicit ``context`` use it.
    """
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(domain_id=ros_domain_id, signal_handler_options=SignalHandlerOptions.NO)
    try:
        yield rclpy.get_default_context()
    finally:
        rclpy.try_shutdown()


@pytest.fixture
def node_process(ros_domain_id: int, tmp_path: Path):
    """Factory: ``node_process('plant', params={...})`` starts a NodeProcess.

    The process runs on this test's domain and logs to ``tmp_path/<name>-<n>.log``;
    every process still running at the end of the test is interrupted, then killed.
    Keyword arguments are those of :class:`bifmorph_nodes.tools.testing.NodeProcess`.
    """
    started: list[NodeProcess] = []

    def start(executable: str | os.PathLike, **kwargs) -> NodeProcess:
        kwargs.setdefault('domain_id', ros_domain_id)
        kwargs.setdefault('log_path', tmp_path / f'{Path(executable).name}-{len(started)}.log')
        process = NodeProcess(executable, **kwargs)
        started.append(process)
        return process.start()

    try:
        yield start
    finally:
        for process in reversed(started):
            process.close()


@pytest.fixture
def probe(ros_context):
    """A :class:`nodes.node_probe.Probe` on this test's ROS domain (node and fault tests)."""
    from nodes.node_probe import Probe

    probe = Probe(ros_context)
    try:
        yield probe
    finally:
        probe.destroy()
