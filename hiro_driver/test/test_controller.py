"""Unit tests of the shared hand controller (pure)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hiro_driver.controller import ControllerConfig, HandController, Mode
from hiro_driver.errors import CommandRejected, ConfigError
from hiro_driver.limits import JointLimits, default_limits
from hiro_interfaces.srv import SetMode
from hiro_msgs_py.joints import JOINT_INDEX, JOINT_STEP_RAD

N = 15


def make(**kw) -> HandController:
    return HandController(ControllerConfig(**kw), default_limits())


def test_modes_match_the_service_constants() -> None:
    for mode in Mode:
        assert getattr(SetMode.Request, f"MODE_{mode.name}") == mode.value


def test_starts_disarmed_with_zero_duty() -> None:
    c = make()
    assert c.mode is Mode.DISARMED
    np.testing.assert_array_equal(c.update(0.0, np.zeros(N)), np.zeros(N))


def test_position_needs_a_measurement_and_starts_at_it() -> None:
    c = make()
    with pytest.raises(CommandRejected, match="no complete"):
        c.set_mode(Mode.POSITION, 0.0)
    q = np.full(N, 0.3)
    c.update(0.0, q)
    c.set_mode(Mode.POSITION, 0.0)
    np.testing.assert_allclose(c.targets, default_limits().clip(q))


def test_position_mode_drives_toward_targets() -> None:
    c = make()
    q = np.zeros(N)
    c.set_mode(Mode.POSITION, 0.0, q)
    target = np.full(N, np.nan)
    target[JOINT_INDEX["index_pip"]] = 0.5
    c.set_joint_targets(target, 0.0)
    c.update(0.0, q)
    duty = c.update(0.0025, q)
    assert duty[JOINT_INDEX["index_pip"]] > 0
    assert np.count_nonzero(duty) == 1  # the others hold at their measured pose


def test_targets_non_finite_or_out_of_range_rejected_and_counted() -> None:
    c = make()
    c.set_mode(Mode.POSITION, 0.0, np.zeros(N))
    before = c.targets.copy()
    t = np.zeros(N)
    t[1] = math.inf
    with pytest.raises(CommandRejected, match="thumb_mcp_pitch"):
        c.set_joint_targets(t, 0.1, present=np.ones(N, bool))
    t = np.zeros(N)
    t[2] = 3.0
    with pytest.raises(CommandRejected, match="thumb_pip"):
        c.set_joint_targets(t, 0.1)
    np.testing.assert_array_equal(c.targets, before)
    assert c.rejected == {"non_finite": 1, "out_of_range": 1}


def test_commands_in_the_wrong_mode_are_rejected() -> None:
    c = make()
    with pytest.raises(CommandRejected, match="POSITION"):
        c.set_joint_targets(np.zeros(N), 0.0)
    with pytest.raises(CommandRejected, match="PWM"):
        c.set_pwm(np.zeros(N), 0.0)
    with pytest.raises(CommandRejected):
        c.step(np.zeros(N, bool), 0.0)
    with pytest.raises(CommandRejected, match="unknown mode"):
        c.set_mode(7, 0.0)
    assert c.rejected["wrong_mode"] == 3


def test_joint_step_raises_one_degree_clamped_to_the_limit() -> None:
    lim = default_limits()
    c = make()
    c.set_mode(Mode.POSITION, 0.0, np.zeros(N))
    steps = np.zeros(N, bool)
    steps[JOINT_INDEX["middle_pip"]] = True
    c.step(steps, 0.0)
    assert c.targets[JOINT_INDEX["middle_pip"]] == pytest.approx(JOINT_STEP_RAD)
    assert c.targets[JOINT_INDEX["middle_mcp_pitch"]] == 0.0
    for _ in range(200):
        c.step(np.ones(N, bool), 0.0)
    np.testing.assert_allclose(c.targets, lim.upper)


def test_pwm_mode_validates_duties() -> None:
    c = make(max_duty=0.6)
    c.set_mode(Mode.PWM, 0.0)
    c.set_pwm(np.full(N, 0.5), 0.0)
    np.testing.assert_allclose(c.update(0.01, np.zeros(N)), 0.5)
    for bad in (np.full(N, 0.7), np.full(N, np.nan), np.zeros(3)):
        with pytest.raises(CommandRejected):
            c.set_pwm(bad, 0.02)
    np.testing.assert_allclose(c.update(0.02, np.zeros(N)), 0.5)


def test_watchdog_zero_in_pwm_and_hold_in_position() -> None:
    c = make(command_timeout_s=0.05)
    c.set_mode(Mode.PWM, 0.0)
    c.set_pwm(np.full(N, 0.4), 0.0)
    assert np.all(c.update(0.04, np.zeros(N)) == 0.4)
    assert np.all(c.update(0.06, np.zeros(N)) == 0.0)
    assert c.watchdog_active and c.watchdog_trips == 1
    c.set_pwm(np.full(N, 0.2), 0.07)
    assert np.all(c.update(0.08, np.zeros(N)) == 0.2) and not c.watchdog_active

    c.set_mode(Mode.POSITION, 1.0, np.zeros(N))
    t = np.full(N, np.nan)
    t[0] = 0.2
    c.set_joint_targets(t, 1.0)
    c.update(1.0, np.zeros(N))
    assert c.update(2.0, np.zeros(N))[0] > 0  # hold: the PID keeps the last target
    assert c.watchdog_active


def test_watchdog_zero_in_position_when_configured() -> None:
    c = make(position_watchdog_action="zero")
    c.set_mode(Mode.POSITION, 0.0, np.zeros(N))
    t = np.full(N, np.nan)
    t[0] = 0.2
    c.set_joint_targets(t, 0.0)
    c.update(0.0, np.zeros(N))
    assert c.update(0.01, np.zeros(N))[0] > 0
    assert np.all(c.update(0.2, np.zeros(N)) == 0)


def test_teach_and_disarm_give_zero_and_force_disarm() -> None:
    c = make()
    c.set_mode(Mode.PWM, 0.0)
    c.set_pwm(np.full(N, 0.3), 0.0)
    c.set_mode(Mode.TEACH, 0.01)
    assert np.all(c.update(0.02, np.zeros(N)) == 0)
    c.set_mode(Mode.PWM, 0.03)
    assert np.all(c.update(0.04, np.zeros(N)) == 0)  # PWM starts from zero duties
    c.force_disarm(0.05, "link lost")
    assert c.mode is Mode.DISARMED and c.mode_reason == "link lost"


def test_update_is_always_finite_and_bounded() -> None:
    rng = np.random.default_rng(0)
    c = make(max_duty=0.8)
    c.set_mode(Mode.POSITION, 0.0, np.zeros(N))
    for k in range(1, 2000):
        q = rng.normal(0, 2, N)
        q[rng.random(N) < 0.1] = np.nan
        d = c.update(k * 0.0025, q)
        assert np.all(np.isfinite(d)) and np.all(np.abs(d) <= 0.8)
        if k % 50 == 0:
            c.step(rng.random(N) < 0.5, k * 0.0025)


def test_config_validation_names_the_value() -> None:
    with pytest.raises(ConfigError, match="'stop'"):
        ControllerConfig(pwm_watchdog_action="stop")
    with pytest.raises(ConfigError, match="-1"):
        ControllerConfig(command_timeout_s=-1)


def test_limits() -> None:
    lim = default_limits()
    assert lim.lower.shape == (N,)
    with pytest.raises(ConfigError, match="below"):
        JointLimits(np.ones(N), np.zeros(N))
    with pytest.raises(ConfigError, match="15"):
        JointLimits(np.zeros(3), np.ones(3))
