"""Test harness: private rclpy contexts and installed executables as real processes.

Fixtures
--------
``ros_context``  an initialised private ``rclpy.Context`` (shut down after the test).
``ros_node``     a node on that context plus a ``spin_until(predicate, timeout)`` helper.
``start_exe``    start ``<prefix of pkg>/lib/<pkg>/<exe>`` (resolved through the ament index
                 exactly as ``ros2 run`` does) as a separate process; waits until it is ready
                 and always stops it (SIGINT, then SIGTERM, then SIGKILL of its process group)
                 at teardown, also when the test fails.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest


def executable_path(package: str, exe: str) -> Path:
    """Resolve ``ros2 run <package> <exe>``: ``<prefix>/lib/<package>/<exe>``."""
    from ament_index_python.packages import get_package_prefix

    path = Path(get_package_prefix(package)) / "lib" / package / exe
    if not path.is_file():
        raise FileNotFoundError(f"{path} does not exist: is {package} built (`make build`)?")
    return path


@dataclass
class RunningProcess:
    """A started executable: its Popen, the file its output goes to, and helpers."""

    name: str
    popen: subprocess.Popen[bytes]
    log_path: Path
    _offset: int = field(default=0)

    def output(self) -> str:
        return self.log_path.read_text(errors="replace")

    def wait_for_output(self, pattern: str, timeout: float = 20.0) -> re.Match[str]:
        """Wait until ``pattern`` (a regex) appears in the output; fail with the output if not."""
        regex = re.compile(pattern)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            match = regex.search(self.output())
            if match:
                return match
            if self.popen.poll() is not None:
                pytest.fail(f"{self.name} exited with {self.popen.returncode} before "
                            f"printing {pattern!r}; output:\n{self.output()[-4000:]}")
            time.sleep(0.05)
        pytest.fail(f"{self.name} did not print {pattern!r} within {timeout} s; "
                    f"output:\n{self.output()[-4000:]}")

    def stop(self, sig: int = signal.SIGINT, timeout: float = 10.0) -> int | None:
        """Send ``sig`` to the process group, escalate to SIGTERM then SIGKILL; return the code."""
        if self.popen.poll() is None:
            for s, wait in ((sig, timeout), (signal.SIGTERM, 5.0), (signal.SIGKILL, 5.0)):
                try:
                    os.killpg(self.popen.pid, s)
                except ProcessLookupError:
                    break
                try:
                    self.popen.wait(wait)
                    break
                except subprocess.TimeoutExpired:
                    continue
        # the group may hold children (the ROS wheels re-exec python once): end them all
        try:
            os.killpg(self.popen.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        return self.popen.returncode


@pytest.fixture
def start_exe(tmp_path: Path) -> Iterator[Callable[..., RunningProcess]]:
    """Factory: ``start_exe(pkg, exe, args=(), ready=regex|callable|None, timeout=30, env=None)``."""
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
        path = executable_path(package, exe)
        log_path = tmp_path / f"{package}.{exe}.{len(started)}.log"
        log = open(log_path, "wb")  # noqa: SIM115 - closed by the OS when the child ends
        full_env = {**os.environ, "PYTHONUNBUFFERED": "1", "RCUTILS_LOGGING_BUFFERED_STREAM": "0",
                    **(env or {})}
        popen = subprocess.Popen(
            [str(path), *args], stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
            env=full_env, start_new_session=True,
        )
        log.close()
        proc = RunningProcess(f"{package}/{exe}", popen, log_path)
        started.append(proc)
        if isinstance(ready, str):
            proc.wait_for_output(ready, timeout)
        elif callable(ready):
            deadline = time.monotonic() + timeout
            while not ready():
                if popen.poll() is not None:
                    pytest.fail(f"{proc.name} exited with {popen.returncode}; "
                                f"output:\n{proc.output()[-4000:]}")
                if time.monotonic() > deadline:
                    pytest.fail(f"{proc.name} not ready within {timeout} s; "
                                f"output:\n{proc.output()[-4000:]}")
                time.sleep(0.05)
        return proc

    try:
        yield start
    finally:
        for proc in reversed(started):
            proc.stop()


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

    def call(self, client: Any, request: Any, timeout: float = 10.0) -> Any:
        """Call a service and wait, polling with spin_once (fast; see ENVIRONMENT.md)."""
        if not self.spin_until(client.service_is_ready, timeout):
            pytest.fail(f"service {client.srv_name} not available within {timeout} s")
        future = client.call_async(request)
        if not self.spin_until(future.done, timeout):
            pytest.fail(f"service {client.srv_name} did not answer within {timeout} s")
        return future.result()


@pytest.fixture
def ros_node(ros_context: Any) -> Iterator[TestNode]:
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    node = Node(f"test_node_{os.getpid()}", context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    try:
        yield TestNode(node, executor)
    finally:
        executor.shutdown()
        node.destroy_node()


def pytest_report_header(config: pytest.Config) -> list[str]:
    return [f"ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID')} "
            f"ROS_AUTOMATIC_DISCOVERY_RANGE={os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE')} "
            f"python={sys.executable}"]
