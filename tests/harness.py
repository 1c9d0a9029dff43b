"""Test harness: private rclpy contexts and installed executables as real processes.

Fixtures
--------
``ros_context``  an initialised private ``rclpy.Context`` (shut down after the test).
``ros_node``     a node on that context plus a ``spin_until(predicate, timeout)`` helper.
``start_exe``    start ``<prefix of pkg>/lib/<pkg>/<exe>`` (resolved through the ament index
                 exactly as ``ros2 run`` does) as a separate process; waits until it is ready
                 and always stops it (SIGINT, then SIGTERM, then SIGKILL of its process group)
                 at teardown, also when the test fails.
``module_ros_node``, ``module_start_exe``  the same, living for a whole test module.
"""

from __future__ import annotations

import os
import re
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from hiro_msgs_py import launch


class RunningProcess(launch.Process):
    """A started executable (see hiro_msgs_py.launch.Process) whose failures fail the test."""

    def wait_for_output(self, pattern: str, timeout: float = 20.0) -> re.Match[str]:
        """Wait until ``pattern`` (a regex) appears in the output; fail with the output if not."""
        try:
            self.wait_until(pattern, timeout)
        except launch.LaunchError as err:
            pytest.fail(str(err))
        match = re.search(pattern, self.output())
        assert match is not None
        return match


def executable_path(package: str, exe: str) -> Path:
    """Resolve ``ros2 run <package> <exe>``: ``<prefix>/lib/<package>/<exe>``."""
    return launch.executable_path(package, exe)


@contextmanager
def process_starter(log_dir: Path) -> Iterator[Callable[..., RunningProcess]]:
    """The ``start_exe`` factory writing its logs to ``log_dir``; stops every process at exit."""
    started: list[RunningProcess] = []

    def start(
        package: str,
        exe: str,
        args: Sequence[str] = (),
        *,
        ready: str | Callable[[], bool] | None = None,
        timeout: float = 30.0,
        env: dict[str, str] | None = None,
    ) -> RunningProcess:
        log_path = log_dir / f"{package}.{exe}.{len(started)}.log"
        try:
            proc = launch.start(package, exe, args, log_path=log_path, env=env)
        except launch.LaunchError as err:
            pytest.fail(str(err))
        running = RunningProcess(proc.name, proc.popen, proc.log_path)
        started.append(running)
        if ready is not None:
            try:
                running.wait_until(ready, timeout)
            except launch.LaunchError as err:
                pytest.fail(str(err))
        return running

    try:
        yield start
    finally:
        for proc in reversed(started):
            proc.stop()


@pytest.fixture
def start_exe(tmp_path: Path) -> Iterator[Callable[..., RunningProcess]]:
    """Factory: ``start_exe(pkg, exe, args=(), ready=regex|callable|None, timeout=30, env=None)``."""
    with process_starter(tmp_path) as start:
        yield start


@pytest.fixture(scope="module")
def module_start_exe(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Callable[..., RunningProcess]]:
    """``start_exe`` whose processes live for the whole test module (one start for many tests)."""
    with process_starter(tmp_path_factory.mktemp("exe")) as start:
        yield start


@pytest.fixture
def ros_context() -> Iterator[Any]:
    """A private, initialised rclpy context."""
    import rclpy

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)


@dataclass
class TestNode:
    """A node on a private context with a single-threaded executor to spin it."""

    node: Any
    executor: Any

    def spin_until(self, predicate: Callable[[], bool], timeout: float = 10.0) -> bool:
        deadline = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > deadline:
                return False
            self.executor.spin_once(timeout_sec=0.01)
        return True

    def spin_for(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.01)

    def call(self, client: Any, request: Any, timeout: float = 10.0, attempts: int = 2) -> Any:
        """Call a service and wait, polling with spin_once (fast; see ENVIRONMENT.md).

        ``service_is_ready`` only says the request path is matched.  Right after it, Fast DDS
        can still drop the *response* (the server logs "failed to send response (timeout):
        client will not receive response": the client's response reader is not matched yet),
        so a request left unanswered for ``timeout`` s is sent again, ``attempts`` times in
        all; the test fails if none is answered.  (Seen once in ~440 tests, on set_mode.)"""
        if not self.spin_until(client.service_is_ready, timeout):
            pytest.fail(f"service {client.srv_name} not available within {timeout} s")
        for _ in range(attempts):
            future = client.call_async(request)
            if self.spin_until(future.done, timeout):
                return future.result()
            client.remove_pending_request(future)
        pytest.fail(f"service {client.srv_name} did not answer within {timeout} s, {attempts} times")


@contextmanager
def node_on(context: Any) -> Iterator[TestNode]:
    """A ``TestNode`` on ``context``, destroyed at exit."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    node = Node(f"test_node_{os.getpid()}", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        yield TestNode(node, executor)
    finally:
        executor.shutdown()
        node.destroy_node()


@pytest.fixture
def ros_node(ros_context: Any) -> Iterator[TestNode]:
    with node_on(ros_context) as node:
        yield node


@pytest.fixture(scope="module")
def module_ros_node() -> Iterator[TestNode]:
    """A ``TestNode`` on its own context for the whole test module (with ``module_start_exe``)."""
    import rclpy

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        with node_on(context) as node:
            yield node
    finally:
        rclpy.try_shutdown(context=context)


def pytest_report_header(config: pytest.Config) -> list[str]:
    return [
        f"ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID')} "
        f"ROS_AUTOMATIC_DISCOVERY_RANGE={os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE')} "
        f"python={sys.executable}"
    ]
