"""declare_config: parameters declared once from a dataclass + an installed defaults YAML."""

from __future__ import annotations

from dataclasses import dataclass

import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter

from hiro_msgs_py import node_utils


@dataclass(frozen=True)
class ExampleConfig:
    rate_hz: float
    port: str
    gains: list[float]
    retries: int = 3

    def __post_init__(self) -> None:
        if self.rate_hz <= 0:
            raise ValueError(f"rate_hz must be > 0, got {self.rate_hz}")


@pytest.fixture
def fake_package(tmp_path, monkeypatch):
    """An ament prefix holding package 'hiro_fake' with config/example.yaml."""
    (tmp_path / "share/ament_index/resource_index/packages").mkdir(parents=True)
    (tmp_path / "share/ament_index/resource_index/packages/hiro_fake").write_text("")
    (tmp_path / "share/hiro_fake/config").mkdir(parents=True)
    (tmp_path / "share/hiro_fake/config/example.yaml").write_text(
        "example:\n  ros__parameters:\n    rate_hz: 200\n    port: /dev/ttyACM0\n    gains: [1, 2]\n"
    )
    monkeypatch.setenv("AMENT_PREFIX_PATH", f"{tmp_path}:" + __import__("os").environ["AMENT_PREFIX_PATH"])
    return tmp_path


def test_defaults_from_yaml_and_overrides(ros_context, fake_package):
    node = Node("example", context=ros_context, parameter_overrides=[Parameter("port", value="/dev/pts/7")])
    try:
        cfg = node_utils.declare_config(node, ExampleConfig, "hiro_fake", "example.yaml")
        assert cfg == ExampleConfig(rate_hz=200.0, port="/dev/pts/7", gains=[1.0, 2.0], retries=3)
        assert isinstance(cfg.rate_hz, float)  # YAML's 200 declared as a double parameter
        assert node.get_parameter("rate_hz").type_ == Parameter.Type.DOUBLE
    finally:
        node.destroy_node()


@pytest.mark.parametrize(("override", "expected"), [(None, []), ([0.5, 0.25], [0.5, 0.25])])
def test_an_empty_list_default_takes_a_float_list_override(ros_context, fake_package, override, expected):
    """An empty default (e.g. the driver's PID overrides, empty = its preset's) accepts a
    `-p gains:=[0.5, 0.25]` override instead of refusing it as a byte array."""
    (fake_package / "share/hiro_fake/config/example.yaml").write_text(
        "example:\n  ros__parameters:\n    rate_hz: 200\n    port: /dev/ttyACM0\n    gains: []\n"
    )
    overrides = [] if override is None else [Parameter("gains", value=override)]
    node = Node("example", context=ros_context, parameter_overrides=overrides)
    try:
        cfg = node_utils.declare_config(node, ExampleConfig, "hiro_fake", "example.yaml")
        assert cfg.gains == expected
    finally:
        node.destroy_node()


def test_validation_error_shows_the_value(ros_context, fake_package):
    node = Node("example", context=ros_context, parameter_overrides=[Parameter("rate_hz", value=-1.0)])
    try:
        with pytest.raises(ValueError, match="rate_hz must be > 0, got -1.0"):
            node_utils.declare_config(node, ExampleConfig, "hiro_fake", "example.yaml")
    finally:
        node.destroy_node()


def test_missing_section_and_unknown_keys(ros_context, fake_package):
    node = Node("other_name", context=ros_context)
    try:
        with pytest.raises(ValueError, match="no 'other_name: ros__parameters:' section"):
            node_utils.declare_config(node, ExampleConfig, "hiro_fake", "example.yaml")
    finally:
        node.destroy_node()
    (fake_package / "share/hiro_fake/config/example.yaml").write_text(
        "example:\n  ros__parameters:\n    rate_hz: 1.0\n    port: x\n    gains: [1.0]\n    typo: 2\n"
    )
    node = Node("example", context=ros_context)
    try:
        with pytest.raises(ValueError, match=r"unknown parameters \['typo'\]"):
            node_utils.declare_config(node, ExampleConfig, "hiro_fake", "example.yaml")
    finally:
        node.destroy_node()


# ---------------------------------------------------------------------------- use_sim_time
@pytest.fixture
def sim_time_package(fake_package):
    (fake_package / "share/hiro_fake/config/example.yaml").write_text(
        "example:\n  ros__parameters:\n    use_sim_time: true\n    rate_hz: 200\n"
        "    port: /dev/ttyACM0\n    gains: [1, 2]\n"
    )
    return fake_package


@pytest.mark.parametrize(("override", "expected"), [(None, True), (False, False)])
def test_use_sim_time_defaults_from_the_yaml(ros_context, sim_time_package, override, expected):
    overrides = [] if override is None else [Parameter("use_sim_time", value=override)]
    node = Node("example", context=ros_context, parameter_overrides=overrides)
    try:
        assert node.get_parameter("use_sim_time").value is False  # rclpy's own default
        node_utils.declare_config(node, ExampleConfig, "hiro_fake", "example.yaml")
        assert node.get_parameter("use_sim_time").value is expected
        assert node.get_clock().ros_time_is_active is expected  # the TimeSource followed
    finally:
        node.destroy_node()


# ----------------------------------------------------------------------------- ServiceCall
@pytest.fixture
def spun(ros_context):
    """Two nodes on one executor spinning in a background thread (as run_node's job mode)."""
    import threading

    from rclpy.executors import SingleThreadedExecutor

    executor = SingleThreadedExecutor(context=ros_context)
    nodes = [Node(name, context=ros_context) for name in ("caller", "server")]
    for node in nodes:
        executor.add_node(node)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    yield nodes
    executor.shutdown(timeout_sec=1.0)
    for node in nodes:
        node.destroy_node()
    thread.join(timeout=2.0)


def test_service_call_is_resent_until_a_late_server_answers(spun):
    import time

    from std_srvs.srv import Trigger

    caller, server = spun
    answered: list[int] = []

    def on_trigger(request, response):
        answered.append(1)
        response.success, response.message = True, "late but here"
        return response

    client = caller.create_client(Trigger, "late_trigger")
    call = node_utils.ServiceCall(client, Trigger.Request(), timeout_s=15.0, retry_s=0.3)
    time.sleep(1.0)  # the first request went out before any server existed: lost
    assert call.poll() is None
    server.create_service(Trigger, "late_trigger", on_trigger)
    result = call.wait()
    assert result.success and result.message == "late but here"
    assert len(answered) >= 1


def test_service_call_gives_up_at_its_deadline(spun):
    import time

    from std_srvs.srv import Trigger

    caller, _ = spun
    client = caller.create_client(Trigger, "nobody_serves_this")
    start = time.monotonic()
    with pytest.raises(node_utils.ServiceCallError, match=r"nobody: no response within 0.5 s"):
        node_utils.ServiceCall(client, Trigger.Request(), timeout_s=0.5, what="nobody").wait()
    assert 0.5 <= time.monotonic() - start < 3.0


# -------------------------------------------------------------------------------- run_node
RUN_NODE_SCRIPT = """
import sys, time
from rclpy.node import Node
from hiro_msgs_py.node_utils import run_node

class Worker(Node):
    def __init__(self):
        super().__init__("worker")
        self.ticks = 0
        self.create_timer(0.01, self._tick)

    def _tick(self):
        self.ticks += 1
        if sys.argv[1] == "raise" and self.ticks == 5:
            raise RuntimeError("boom in a callback")

def job(node):
    deadline = time.monotonic() + 30
    while node.ticks < 20 and time.monotonic() < deadline:
        time.sleep(0.01)
    print("ticks", node.ticks, flush=True)
    return 7 if node.ticks >= 20 else 3

sys.exit(run_node(Worker, [], job=job))
"""


@pytest.mark.parametrize(("mode", "code", "text"), [("ok", 7, "ticks 2"), ("raise", 1, "boom in a callback")])
def test_run_node_job_returns_its_code_and_a_failed_callback_ends_it(mode, code, text, tmp_path):
    import subprocess
    import sys

    script = tmp_path / "worker.py"
    script.write_text(RUN_NODE_SCRIPT)
    res = subprocess.run(
        [sys.executable, str(script), mode], capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL
    )
    assert res.returncode == code, res.stdout + res.stderr
    assert text in res.stdout + res.stderr
    if mode == "raise":
        assert "a callback failed: RuntimeError: boom in a callback" in res.stderr
        assert "ticks" not in res.stdout  # the job was interrupted, not left waiting 30 s
