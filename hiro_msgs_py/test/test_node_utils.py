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
    node = Node("example", context=ros_context,
                parameter_overrides=[Parameter("port", value="/dev/pts/7")])
    try:
        cfg = node_utils.declare_config(node, ExampleConfig, "hiro_fake", "example.yaml")
        assert cfg == ExampleConfig(rate_hz=200.0, port="/dev/pts/7", gains=[1.0, 2.0], retries=3)
        assert isinstance(cfg.rate_hz, float)  # YAML's 200 declared as a double parameter
        assert node.get_parameter("rate_hz").type_ == Parameter.Type.DOUBLE
    finally:
        node.destroy_node()


def test_validation_error_shows_the_value(ros_context, fake_package):
    node = Node("example", context=ros_context,
                parameter_overrides=[Parameter("rate_hz", value=-1.0)])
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
