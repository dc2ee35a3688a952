"""A probe node in the test process: publish hand-built messages, collect, set parameters.

Node tests start the node under test as its own process (``node_process``)
and talk to it through :class:`Probe` on the test's own ROS domain
(``probe`` fixture in this directory's conftest).
"""
from __future__ import annotations

import os
import subprocess
import time

from rcl_interfaces.srv import SetParameters, SetParametersAtomically
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

from bifmorph_nodes.tools.testing import resolve_executable, ros_arguments

#: Wall seconds allowed for one exchange with a node on this loaded 2-core machine.
EXCHANGE_TIMEOUT = 60.0
#: Wall seconds before a service request is sent again.
SERVICE_RETRY = 3.0


class Probe:
    """One rclpy node with its own executor on the default (test) context."""

    def __init__(self, context):
        import rclpy

        self.node = rclpy.create_node("test_probe", context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self._clients = {}

    def publisher(self, msg_type, topic, qos):
        return self.node.create_publisher(msg_type, topic, qos)

    def collect(self, msg_type, topic, qos) -> list:
        """Subscribe; every message received lands in the returned list."""
        received: list = []
        self.node.create_subscription(msg_type, topic, received.append, qos)
        return received

    def spin_until(self, condition, timeout: float = EXCHANGE_TIMEOUT) -> bool:
        """Spin until ``condition()`` holds; False after ``timeout`` seconds."""
        deadline = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > deadline:
                return False
            self.executor.spin_once(timeout_sec=0.02)
        return True

    def spin_for(self, seconds: float) -> None:
        self.spin_until(lambda: False, timeout=seconds)

    def wait_for_subscribers(self, publisher, count: int = 1) -> None:
        assert self.spin_until(lambda: publisher.get_subscription_count() >= count), \
            f"nobody subscribed to {publisher.topic_name}"

    def call(self, srv_type, name: str, request, timeout: float = EXCHANGE_TIMEOUT):
        client = self._clients.get(name)
        if client is None:
            client = self._clients[name] = self.node.create_client(srv_type, name)
        assert client.wait_for_service(timeout_sec=timeout), f"service {name} not available"
        # A request sent just after discovery can lose its response (the server's
        # response writer has not matched our reader yet): ask again; every
        # request made here is idempotent.
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            future = client.call_async(request)
            if self.spin_until(future.done, SERVICE_RETRY):
                return future.result()
            client.remove_pending_request(future)
        raise AssertionError(f"no answer from {name} in {timeout} s")

    def set_parameters(self, node: str, *parameters: Parameter):
        """``/<node>/set_parameters`` with one request; returns the results."""
        request = SetParameters.Request(
            parameters=[p.to_parameter_msg() for p in parameters])
        return self.call(SetParameters, f"/{node}/set_parameters", request).results

    def set_atomically(self, node: str, *parameters: Parameter):
        """``/<node>/set_parameters_atomically``: all or none; returns the one result."""
        request = SetParametersAtomically.Request(
            parameters=[p.to_parameter_msg() for p in parameters])
        return self.call(SetParametersAtomically, f"/{node}/set_parameters_atomically",
                         request).result

    def set_one(self, node: str, name: str, value, type_=None):
        """Set one parameter; returns its SetParametersResult."""
        parameter = Parameter(name, type_, value) if type_ else Parameter(name, value=value)
        (result,) = self.set_parameters(node, parameter)
        return result

    def destroy(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


def assert_rejected(result, *fragments: str) -> None:
    """The change was refused with a reason holding every fragment (case-sensitive)."""
    assert not result.successful, "the invalid value was accepted"
    for fragment in fragments:
        assert fragment in result.reason, (fragment, result.reason)


def start_up_failures(executable: str, overrides: list[dict], env_domain: int,
                      timeout: float = 120.0) -> list[tuple[int, str]]:
    """Start ``executable`` once per override set, all at once; (exit code, stderr) each."""
    env = {**os.environ, "ROS_DOMAIN_ID": str(env_domain),
           "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    path = resolve_executable(executable)
    processes = [subprocess.Popen([path, *ros_arguments(params=params)], env=env,
                                  stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                  stderr=subprocess.PIPE, text=True)
                 for params in overrides]
    results = []
    try:
        for process in processes:
            _, stderr = process.communicate(timeout=timeout)
            results.append((process.returncode, stderr))
    finally:
        for process in processes:
            if process.poll() is None:
                process.kill()
                process.wait()
    return results


def assert_start_up_refused(executable: str, cases, domain_id: int) -> None:
    """Each ``(params, fragments)`` case exits with code 2 and one stderr line naming them."""
    results = start_up_failures(executable, [params for params, _ in cases], domain_id)
    for (params, fragments), (code, stderr) in zip(cases, results, strict=True):
        lines = stderr.strip().splitlines()
        assert code == 2, (params, code, stderr)
        assert len(lines) == 1, (params, stderr)
        for fragment in fragments:
            assert fragment in lines[0], (params, fragment, lines[0])
