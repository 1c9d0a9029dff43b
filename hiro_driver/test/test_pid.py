"""Unit tests of the vectorised PID (pure)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from hiro_driver.errors import ConfigError
from hiro_driver.pid import PAPER_KI, PAPER_KP, JointPid, PidConfig

N = 15


def test_defaults_are_the_papers_and_match_the_installed_yaml() -> None:
    cfg = PidConfig()
    assert cfg.kp == PAPER_KP == 0.5 and cfg.ki == PAPER_KI == 0.1
    params = yaml.safe_load((Path(__file__).parents[1] / "config" / "driver.yaml").read_text())
    p = params["driver"]["ros__parameters"]
    assert p["kp"] == [cfg.kp] and p["ki"] == [cfg.ki] and p["kd"] == [cfg.kd]
    assert p["integral_limit"] == cfg.integral_limit


def test_sign_convention_positive_duty_flexes() -> None:
    pid = JointPid()
    # joint below its target (e = q_m - q_d < 0) -> positive duty (pull the tendon)
    duty = pid.update(np.zeros(N), np.full(N, 0.2), 0.01)
    assert np.all(duty > 0)
    pid.reset()
    duty = pid.update(np.full(N, 0.2), np.zeros(N), 0.01)
    assert np.all(duty < 0)


def test_discrete_form_matches_the_formula() -> None:
    cfg = PidConfig(kp=0.5, ki=0.1, kd=0.02, integral_limit=10.0)
    pid = JointPid(cfg)
    dt = 0.0025
    q_d = np.linspace(0.0, 0.5, N)
    errors = [np.full(N, 0.01) * k for k in (3, 2, 1)]
    integral = np.zeros(N)
    prev = None
    for e in errors:
        integral += e * dt
        de = np.zeros(N) if prev is None else (e - prev) / dt
        expected = -(0.5 * e + 0.1 * integral + 0.02 * de)
        got = pid.update(q_d + e, q_d, dt)
        np.testing.assert_allclose(got, expected, atol=1e-12)
        prev = e


def test_per_joint_gains() -> None:
    kp = np.arange(N) * 0.1
    pid = JointPid(PidConfig(kp=list(kp), ki=0.0))
    duty = pid.update(np.zeros(N), np.full(N, 0.1), 0.01)
    np.testing.assert_allclose(duty, kp * 0.1)


def test_output_clamped_and_integral_does_not_wind_up() -> None:
    pid = JointPid(PidConfig(kp=0.5, ki=0.1, max_duty=0.3, integral_limit=10.0))
    for _ in range(10_000):  # 10 s saturated at 1 rad error
        duty = pid.update(np.zeros(N), np.ones(N), 0.001)
        assert np.all(np.abs(duty) <= 0.3)
    # conditional integration: integral stopped growing while saturated
    assert np.all(np.abs(pid.integral) < 0.01)
    # once the error reverses, the output leaves saturation at once
    duty = pid.update(np.full(N, 1.05), np.ones(N), 0.001)
    assert np.all(duty < 0)


def test_integral_limit_bounds_the_integral_term() -> None:
    pid = JointPid(PidConfig(kp=0.0, ki=0.1, integral_limit=0.05))
    for _ in range(5000):
        duty = pid.update(np.zeros(N), np.full(N, 0.01), 0.01)
    np.testing.assert_allclose(duty, 0.05)


def test_reset_clears_memory_per_joint() -> None:
    pid = JointPid(PidConfig(ki=1.0))
    for _ in range(10):
        pid.update(np.zeros(N), np.full(N, 0.1), 0.01)
    mask = np.zeros(N, dtype=bool)
    mask[:3] = True
    pid.reset(mask)
    assert np.all(pid.integral[:3] == 0) and np.all(pid.integral[3:] != 0)


def test_non_finite_input_gives_zero_duty_for_that_joint() -> None:
    pid = JointPid()
    q = np.zeros(N)
    q[4] = np.nan
    d = np.full(N, 0.1)
    d[7] = np.inf
    duty = pid.update(q, d, 0.01)
    assert np.all(np.isfinite(duty)) and duty[4] == 0 and duty[7] == 0 and duty[0] > 0


@pytest.mark.parametrize(
    "bad",
    [{"kp": -1.0}, {"ki": [0.1, 0.2]}, {"kd": math.nan}, {"max_duty": 0.0}, {"max_duty": 1.5}, {"integral_limit": -1}],
)
def test_bad_config_is_rejected_with_the_value(bad: dict) -> None:
    with pytest.raises(ConfigError) as err:
        PidConfig(**bad)
    assert str(list(bad.values())[0]).split(",")[0].strip("[") in str(err.value)


def test_bad_dt_raises() -> None:
    with pytest.raises(ValueError, match="dt"):
        JointPid().update(np.zeros(N), np.zeros(N), 0.0)


@settings(max_examples=200, deadline=None)
@given(
    st.lists(st.one_of(st.floats(-1e6, 1e6), st.just(math.nan), st.just(math.inf)), min_size=N, max_size=N),
    st.floats(1e-5, 1.0),
    st.floats(0.01, 1.0),
)
def test_output_always_finite_and_bounded(q: list[float], dt: float, max_duty: float) -> None:
    pid = JointPid(PidConfig(kp=0.5, ki=0.1, kd=0.01, max_duty=max_duty))
    for _ in range(3):
        duty = pid.update(q, np.zeros(N), dt)
        assert np.all(np.isfinite(duty)) and np.all(np.abs(duty) <= max_duty)


def test_closed_loop_on_the_plant_converges() -> None:
    from hiro_driver.plant import HandPlant

    plant = HandPlant()
    pid = JointPid()
    target = plant.params.limits.clip(np.full(N, 0.6))
    dt = 0.0025
    for _ in range(int(20.0 / dt)):
        plant.step(pid.update(plant.q, target, dt), dt)
    assert np.max(np.abs(plant.q - target)) < math.radians(1.0)
