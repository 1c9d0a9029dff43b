"""The sim node's parameters: validation and the driver's controller defaults."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from hiro_driver.driver_config import CONTROLLER_PARAMETERS, DriverConfig
from hiro_sim.errors import SimConfigError
from hiro_sim.sim_config import SimConfig

ROOT = Path(__file__).resolve().parents[2]


def _params(path: Path, node: str) -> dict:
    return yaml.safe_load(path.read_text())[node]["ros__parameters"]


def test_yaml_defaults_are_valid_and_complete() -> None:
    """sim.yaml + the driver's controller defaults give every field, and nothing twice."""
    params = _params(ROOT / "hiro_sim/config/sim.yaml", "sim")
    driver = _params(ROOT / "hiro_driver/config/driver.yaml", "driver")
    assert not set(params) & set(CONTROLLER_PARAMETERS), "controller defaults belong to the driver"
    merged = {**{k: driver[k] for k in CONTROLLER_PARAMETERS}, **params}
    assert set(merged) == set(SimConfig.__dataclass_fields__)
    cfg = SimConfig(**merged)  # validates
    for name, value in merged.items():  # and keeps every value as the YAML gives it
        got = getattr(cfg, name)
        assert (list(got) if isinstance(got, tuple) else got) == value, name


def test_controller_defaults_are_the_drivers() -> None:
    sim, driver = SimConfig(), DriverConfig()
    for name in CONTROLLER_PARAMETERS:
        assert getattr(sim, name) == getattr(driver, name), name
    assert sim.controller_config() == driver.controller_config()


@pytest.mark.parametrize(
    "bad, match",
    [
        (dict(task="juggling"), "juggling"),
        (dict(time_mode="slow"), "slow"),
        (dict(camera_rate_hz=100.0), "100"),
        (dict(control_rate_hz=-1.0), "-1.0"),
        (dict(kp=[0.5, 0.5]), "kp"),
    ],
)
def test_bad_values_are_named_in_the_error(bad: dict, match: str) -> None:
    with pytest.raises((SimConfigError, ValueError), match=match):
        SimConfig(**bad)


def test_physics_steps_per_tick() -> None:
    assert SimConfig().physics_steps_per_tick(0.002) == 1
    assert SimConfig(control_rate_hz=250.0).physics_steps_per_tick(0.002) == 2
    with pytest.raises(SimConfigError, match="whole number"):
        SimConfig(control_rate_hz=300.0).physics_steps_per_tick(0.002)
