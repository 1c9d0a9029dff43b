"""Unit tests of the vectorised PID (pure)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from hiro_driver.controller import HandController, Mode
from hiro_driver.driver_config import DriverConfig
from hiro_driver.errors import ConfigError
from hiro_driver.limits import default_limits
from hiro_driver.pid import PAPER_KI, PAPER_KP, JointPid, PidConfig
from hiro_driver.pid_presets import DEFAULT_PRESET, counts_per_rad, load_preset
from hiro_driver.plant import HandPlant, PlantParams

N = 15


def test_defaults_are_the_default_preset_named_in_the_installed_yaml() -> None:
    params = yaml.safe_load((Path(__file__).parents[1] / "config" / "driver.yaml").read_text())
    p = params["driver"]["ros__parameters"]
    assert p["pid_preset"] == DEFAULT_PRESET
    assert p["kp"] == p["ki"] == p["kd"] == p["integral_limit"] == []  # no second copy of the gains
    cfg, preset = PidConfig(), load_preset(DEFAULT_PRESET)
    assert preset.units == "si"
    assert [cfg.kp, cfg.ki, cfg.kd] == [list(preset.kp), list(preset.ki), list(preset.kd)]
    assert cfg.integral_limit == preset.integral_limit
    assert DriverConfig().controller_config().pid == cfg


def test_paper_si_preset_is_the_papers_gains_in_radians_and_duty() -> None:
    cfg = DriverConfig(pid_preset="paper_si").controller_config().pid
    assert cfg.kp == [PAPER_KP] and cfg.ki == [PAPER_KI] and cfg.kd == [0.0] and cfg.integral_limit == 0.5


def test_paper_counts_preset_is_the_literal_reading() -> None:
    """The kernel with the converted gains gives, in PWM counts, what Eq. 6-7 computes from
    potentiometer counts with a plain sum at the board's loop rate."""
    preset = load_preset("paper_counts")
    assert (preset.units, preset.kp, preset.ki, preset.loop_rate_hz, preset.pwm_full_scale) == (
        "counts",
        (0.5,),
        (0.1,),
        500.0,
        799.0,
    )
    pid = JointPid(DriverConfig(pid_preset="paper_counts").controller_config().pid)
    c = counts_per_rad()
    assert c == pytest.approx(4096 / math.radians(300))
    rng = np.random.default_rng(3)
    dt = 1.0 / preset.loop_rate_hz
    q_d = rng.integers(1500, 2500, N).astype(float)  # targets, counts
    total = np.zeros(N)
    for _ in range(40):
        q_m = q_d + rng.integers(-30, 30, N)  # measured, counts
        e = q_m - q_d
        total += e  # plain sum, once per loop
        literal = 0.5 * e + 0.1 * total  # PWM counts, Eq. 7 (kd = 0); never near saturation here
        duty = pid.update(q_m / c, q_d / c, dt)
        np.testing.assert_allclose(-duty * 799.0, literal, rtol=1e-9, atol=1e-9)


def test_overrides_are_in_the_presets_units_and_bad_presets_are_refused(tmp_path: Path) -> None:
    cfg = DriverConfig(pid_preset="paper_counts", kp=[1.0], integral_limit=[799.0]).controller_config().pid
    assert cfg.kp == [pytest.approx(1.0 * counts_per_rad() / 799.0)] and cfg.integral_limit == pytest.approx(1.0)
    with pytest.raises(ConfigError, match="unknown PID preset 'fast'"):
        DriverConfig(pid_preset="fast")
    bad = tmp_path / "pid_bad.yaml"
    bad.write_text("pid_preset: {units: volts, kp: [1.0], ki: [0.0], integral_limit: 0.5}\n")
    with pytest.raises(ConfigError, match="units must be one of"):
        DriverConfig(pid_preset=str(bad))
    bad.write_text("pid_preset: {units: counts, kp: [1.0], ki: [0.0], integral_limit: 0.5}\n")
    with pytest.raises(ConfigError, match="loop_rate_hz must be > 0"):
        load_preset(str(bad))
    own = tmp_path / "pid_mine.yaml"
    own.write_text("pid_preset: {units: si, kp: [2.0], ki: [1.0], kd: [0.01], integral_limit: 0.3}\n")
    mine = DriverConfig(pid_preset=str(own)).controller_config().pid
    assert (mine.kp, mine.ki, mine.kd, mine.integral_limit) == ([2.0], [1.0], [0.01], 0.3)
    with pytest.raises(ConfigError, match="cannot read PID preset"):
        DriverConfig(pid_preset=str(tmp_path / "absent.yaml"))


@pytest.mark.parametrize(("preset", "moves"), [(DEFAULT_PRESET, True), ("paper_si", False)])
def test_one_degree_step_on_the_emulator_plant(preset: str, moves: bool) -> None:
    """The emulator's plant under the driver's controller at its 400 Hz: with the default preset
    a +1 deg step moves the joint by >= 0.8 deg within 0.5 s (paper_si: 1 deg gives 0.87 %
    duty, inside the 3 % deadband: it does not move)."""
    limits = default_limits()
    ctrl = HandController(DriverConfig(pid_preset=preset).controller_config(), limits)
    plant = HandPlant(PlantParams())
    plant.q[:] = limits.clip(np.full(N, 0.2))
    dt, now = 1.0 / 400.0, 0.0
    ctrl.set_mode(Mode.POSITION, now, plant.q.copy())
    for _ in range(200):  # settle where it is
        now += dt
        ctrl.set_joint_targets(ctrl.targets, now)
        plant.step(ctrl.update(now, plant.q.copy()), dt)
    q0, target = plant.q.copy(), plant.q + math.radians(1.0)
    moved = np.zeros(N)
    for _ in range(200):  # 0.5 s
        now += dt
        ctrl.set_joint_targets(target, now)
        plant.step(ctrl.update(now, plant.q.copy()), dt)
        moved = np.maximum(moved, np.degrees(plant.q - q0))
    if moves:
        assert moved.min() >= 0.8, moved
    else:
        assert moved.max() < 0.1, moved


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
