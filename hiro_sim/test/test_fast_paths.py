"""The per-control-period fast paths give the same numbers as the straightforward code.

The simulator's tick runs the driver's own PID, controller and potentiometer model; their
arithmetic is now compiled (``hiro_driver.kernels``, numba) and, in the simulator, fused into one
call per tick.  Each is checked here against a reference: the previous, plain-numpy formulation
(kept below verbatim) or the module's own reference functions (``mix_duties``,
``apply_deadband``).  Equality is exact (``==``; only the sign of a zero may differ), including
whole 1500-tick closed-loop trajectories of the simulator.
"""

from __future__ import annotations

import numpy as np
import pytest

from hiro_driver.calibration import Calibration, default_calibration_path
from hiro_driver.controller import ControllerConfig, HandController, Mode
from hiro_driver.kernels import ACTION_PID, ACTION_PWM
from hiro_driver.limits import default_limits
from hiro_driver.pid import JointPid, PidConfig, broadcast_gain
from hiro_driver.plant import PlantParams, apply_deadband
from hiro_driver.sensor_model import PotentiometerModel, SensorParams
from hiro_msgs_py.joints import NUM_JOINTS
from hiro_sim.actuation import MotorCommands, mix_duties
from hiro_sim.sim_runner import HandSimRunner
from hiro_sim.simulation import Simulation

N = NUM_JOINTS


class ReferencePid:
    """The PID update before the fast path (hiro_driver.pid, verbatim arithmetic)."""

    def __init__(self, config: PidConfig) -> None:
        self.config = config
        self.kp = broadcast_gain(config.kp, "kp")
        self.ki = broadcast_gain(config.ki, "ki")
        self.kd = broadcast_gain(config.kd, "kd")
        self.integral = np.zeros(N)
        self._prev_error = np.full(N, np.nan)

    def reset(self, mask: np.ndarray | None = None) -> None:
        m = np.ones(N, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        self.integral[m] = 0.0
        self._prev_error[m] = np.nan

    def update(self, measured: np.ndarray, desired: np.ndarray, dt: float) -> np.ndarray:
        e = np.asarray(measured, dtype=np.float64) - np.asarray(desired, dtype=np.float64)
        bad = ~np.isfinite(e)
        e = np.where(bad, 0.0, e)
        have_prev = np.isfinite(self._prev_error)
        de = np.where(have_prev, (e - np.where(have_prev, self._prev_error, 0.0)) / dt, 0.0)
        max_duty = self.config.max_duty
        trial_integral = self.integral + e * dt
        q_r = self.kp * e + self.ki * trial_integral + self.kd * de
        duty = -q_r
        winding = (np.abs(duty) > max_duty) & (np.sign(duty) == -np.sign(e))
        self.integral = np.where(winding, self.integral, trial_integral)
        with np.errstate(divide="ignore", invalid="ignore"):
            i_max = np.where(self.ki > 0, self.config.integral_limit / self.ki, 0.0)
        self.integral = np.clip(self.integral, -i_max, i_max)
        q_r = self.kp * e + self.ki * self.integral + self.kd * de
        duty = np.clip(-q_r, -max_duty, max_duty)
        self._prev_error = e
        if bad.any():
            duty[bad] = 0.0
            self.reset(bad)
        return duty


def reference_read(model: PotentiometerModel, rng: np.random.Generator, q: np.ndarray) -> np.ndarray:
    """PotentiometerModel.read before the fast path."""
    counts = model.ideal_counts(q)
    if model.params.noise_counts > 0:
        counts = counts + model.params.noise_counts * rng.standard_normal(counts.shape)
    return np.clip(np.rint(counts), 0, model.params.adc_max).astype(np.uint16)


PID_CONFIGS = [
    PidConfig(),  # the paper's gains: never saturates here
    PidConfig(kp=6.0, ki=6.0, kd=0.05, integral_limit=1.0),  # saturates, derivative on
    PidConfig(
        kp=list(np.linspace(0.2, 9.0, N)), ki=[0.0] * 7 + [2.0] * 8, kd=0.0, max_duty=0.3, integral_limit=0.2
    ),  # per-joint gains, some ki = 0
]


@pytest.mark.parametrize("config", PID_CONFIGS)
def test_pid_matches_the_reference_step_by_step(config: PidConfig) -> None:
    rng = np.random.default_rng(11)
    pid, ref = JointPid(config), ReferencePid(config)
    target = rng.uniform(-0.3, 1.4, N)
    q = target + rng.normal(0.0, 0.5, N)
    for k in range(600):
        q = q + rng.normal(0.0, 0.05, N)
        meas = q.copy()
        if k % 97 == 13:
            meas[rng.integers(N)] = np.nan  # a lost reading
        if k % 131 == 50:
            meas[rng.integers(N)] = np.inf
        if k % 89 == 40:
            mask = rng.random(N) < 0.3
            pid.reset(mask)
            ref.reset(mask)
        if k == 300:
            pid.reset()
            ref.reset()
        dt = float(rng.choice([0.002, 0.0025, 0.01]))
        got, want = pid.update(meas, target, dt), ref.update(meas, target, dt)
        assert np.array_equal(got, want), f"step {k}: {got} != {want}"
        assert np.array_equal(pid.integral, ref.integral), f"step {k}: integral"
        assert np.all(np.isfinite(got)) and np.all(np.abs(got) <= config.max_duty)


def test_pid_returns_a_new_array_each_update() -> None:
    pid = JointPid()
    a = pid.update(np.zeros(N), np.full(N, 0.1), 0.002)
    b = pid.update(np.zeros(N), np.full(N, 0.1), 0.002)
    assert a is not b and not np.shares_memory(a, b)


@pytest.mark.parametrize("config", PID_CONFIGS)
def test_controller_update_matches_the_reference(config: PidConfig) -> None:
    ctrl_cfg = ControllerConfig(pid=config, max_duty=config.max_duty)
    ctrl = HandController(ctrl_cfg, default_limits())
    ref = ReferencePid(ctrl.pid.config)
    rng = np.random.default_rng(5)
    limits = ctrl.limits
    q = (limits.lower + limits.upper) / 2
    ctrl.set_mode(Mode.POSITION, 0.0, q)
    target = rng.uniform(limits.lower, limits.upper)
    ctrl.set_joint_targets(target, 0.0)
    now, previous = 0.0, None
    assert np.array_equal(ctrl.update(now, q), np.zeros(N))  # no dt yet
    for k in range(300):
        last, now = now, now + 0.002
        q = q + rng.normal(0.0, 0.03, N)
        meas = q.copy()
        if k % 50 == 7:
            meas[3] = np.nan
        got = ctrl.update(now, meas)
        want = np.clip(
            np.nan_to_num(ref.update(meas, ctrl.targets, now - last), nan=0.0, posinf=0.0, neginf=0.0),
            -ctrl_cfg.max_duty,
            ctrl_cfg.max_duty,
        )
        assert np.array_equal(got, want), f"step {k}"
        assert previous is None or not np.shares_memory(got, previous)
        previous = got
        if k % 10 == 0:
            ctrl.set_joint_targets(ctrl.targets, now)  # keep the watchdog quiet


def test_controller_pwm_output_is_a_copy_within_limits() -> None:
    ctrl = HandController(ControllerConfig(max_duty=0.5), default_limits())
    ctrl.set_mode(Mode.PWM, 0.0)
    duties = np.linspace(-0.5, 0.5, N)
    ctrl.set_pwm(duties, 0.0)
    out = ctrl.update(0.001, np.zeros(N))
    assert np.array_equal(out, duties) and out is not ctrl.pwm
    out[:] = 0.0
    assert np.array_equal(ctrl.pwm, duties)


@pytest.mark.parametrize("noise", [0.0, 1.0, 2.5])
def test_potentiometer_read_matches_the_reference_and_its_random_stream(noise: float) -> None:
    cal = Calibration.load(default_calibration_path())
    params = SensorParams(noise_counts=noise)
    model = PotentiometerModel(cal, params, seed=42)
    ref_model = PotentiometerModel(cal, params, seed=42)
    ref_rng = np.random.default_rng(42)
    rng = np.random.default_rng(1)
    for k in range(200):
        q = rng.uniform(-2.0, 4.0, N)  # also beyond the ADC range: clipped
        got = model.read(q) if k % 2 else model.read_float(q)
        want = reference_read(ref_model, ref_rng, q)
        assert np.array_equal(got, want), f"step {k}"
        assert (got.dtype == np.uint16) if k % 2 else (got.dtype == np.float64)
    batch = rng.uniform(0.0, 1.5, (7, N))  # the batched shape goes the general way, same stream
    assert np.array_equal(model.read(batch), reference_read(ref_model, ref_rng, batch))
    assert np.array_equal(model.read(batch[0]), reference_read(ref_model, ref_rng, batch[0]))


def test_motor_commands_match_mix_duties_then_apply_deadband() -> None:
    deadband = PlantParams().deadband
    fused = MotorCommands(deadband)
    rng = np.random.default_rng(3)
    out = np.empty(N)
    for _ in range(300):
        u = rng.uniform(-1.5, 1.5, N)
        u[rng.random(N) < 0.2] = 0.0
        u[rng.random(N) < 0.1] = rng.uniform(-deadband, deadband)
        assert np.array_equal(fused(u, out), apply_deadband(mix_duties(u), deadband))
    u[4] = np.nan
    assert np.array_equal(fused(u, out), apply_deadband(mix_duties(u), deadband), equal_nan=True)


def test_simulation_step_writes_the_reference_motor_commands() -> None:
    sim = Simulation("cup", 1)
    u = np.random.default_rng(8).uniform(-1.0, 1.0, N)
    sim.step(u)
    want = apply_deadband(mix_duties(u), sim.deadband)
    assert np.array_equal(sim.data.ctrl[sim._motor_ids], want)
    sim._motor_ctrl = None  # the general path (motors not contiguous in ctrl)
    sim.step(-u)
    assert np.array_equal(sim.data.ctrl[sim._motor_ids], apply_deadband(mix_duties(-u), sim.deadband))


def test_camera_thread_renders_what_render_gives_in_order_and_across_a_task_switch() -> None:
    from hiro_sim.camera import CameraThread

    sim = Simulation("cup", 1)
    camera = CameraThread(sim)
    try:
        expected = []
        for k in range(3):
            sim.step(np.full(N, 0.6), 25)
            camera.submit(k)  # captured now, rendered in the background
            expected.append(sim.render())
        frames = camera.poll(wait=True)  # every finished frame not taken yet, oldest first
        assert [tag for _, tag, _ in frames] == [0, 1, 2]
        for image, tag, render_s in frames:
            assert np.array_equal(image, expected[tag]) and render_s > 0
        sim.reset("foam_grasp", 2)  # another model: the worker rebuilds its renderer
        camera.submit("foam")
        ((image, tag, _),) = camera.poll(wait=True)
        assert tag == "foam" and np.array_equal(image, sim.render())
    finally:
        camera.close()
        sim.close()
    with pytest.raises(RuntimeError, match="closed"):
        camera.submit()


class ReferenceTick:
    """One simulator control period the plain-numpy way (the code before the fused kernel):
    per-tick noise draws, numpy calibration, ``ReferencePid``, numpy clip, ``mix_duties`` +
    ``apply_deadband`` into ``data.ctrl``.  The mode/watchdog logic is the controller's own
    ``plan`` (Python, unchanged), run on a second controller."""

    def __init__(self, sim: Simulation, config: ControllerConfig, seed: int) -> None:
        self.sim = sim
        self.ctrl = HandController(config, default_limits())
        self.ctrl.pid = ReferencePid(self.ctrl.pid.config)  # type: ignore[assignment]
        self.cal = Calibration.load(default_calibration_path())
        self.model = PotentiometerModel(self.cal, SensorParams(noise_counts=1.0), seed=seed)
        self.rng = np.random.default_rng(seed)
        self.measured = self.read()

    def read(self) -> np.ndarray:
        counts = reference_read(self.model, self.rng, self.sim.joint_positions())
        return self.cal.sign * (counts.astype(np.float64) - self.cal.offset) * self.cal.scale

    def tick(self) -> np.ndarray:
        sim, ctrl = self.sim, self.ctrl
        self.measured = q = self.read()
        np.copyto(ctrl._last_measured, q)
        action, dt = ctrl.plan(sim.time)
        m = ctrl.config.max_duty
        if action == ACTION_PID:
            out = ctrl.pid.update(q, ctrl.targets, dt)
        elif action == ACTION_PWM:
            out = ctrl.pwm
        else:
            out = np.zeros(N)
        duties = np.clip(np.nan_to_num(out, nan=0.0, posinf=0.0, neginf=0.0), -m, m)
        sim.data.ctrl[sim._motor_ids] = apply_deadband(mix_duties(duties), sim.deadband)
        sim.advance(1)
        return duties


def _script(k: int, rng: np.random.Generator, runners: list) -> None:
    """The same commands to every runner at tick ``k``: targets, steps, a watchdog timeout,
    PWM, TEACH with wearer targets, POSITION again."""
    for r in runners:
        ctrl, sim = (r.controller, r.sim) if isinstance(r, HandSimRunner) else (r.ctrl, r.sim)
        lim = ctrl.limits
        state = np.random.default_rng([k, 99])  # same draws for every runner
        if k == 0:
            ctrl.set_mode(Mode.POSITION, sim.time, r.measured)
        if k < 500 and k % 5 == 0:
            ctrl.set_joint_targets(state.uniform(lim.lower, lim.upper * 0.8), sim.time)
        if k == 600:
            ctrl.step(state.random(N) < 0.5, sim.time)  # then silence: the watchdog trips
        if k == 800:
            ctrl.set_mode(Mode.PWM, sim.time, r.measured)
        if 800 <= k < 1000 and k % 10 == 0:
            ctrl.set_pwm(state.uniform(-1.0, 1.0, N) * ctrl.config.max_duty, sim.time)
        if k == 1000:
            ctrl.set_mode(Mode.TEACH, sim.time, r.measured)
            sim.set_glove(True, state.uniform(lim.lower, lim.upper))
        if k == 1200:
            sim.set_glove(False)
            ctrl.set_mode(Mode.POSITION, sim.time, r.measured)


@pytest.mark.parametrize(
    "config",
    [
        ControllerConfig(),
        ControllerConfig(pid=PID_CONFIGS[1], max_duty=1.0),
        ControllerConfig(pid=PID_CONFIGS[2], max_duty=0.3, position_watchdog_action="zero"),
    ],
)
def test_fused_tick_trajectory_is_bit_identical_to_the_numpy_reference(config) -> None:
    """1500 closed-loop ticks: HandSimRunner.tick (one fused kernel call) against the numpy
    reference step by step: readings, duties and the whole MuJoCo state, exactly."""
    fused = HandSimRunner(Simulation("cup", 3), config, seed=7)
    ref = ReferenceTick(Simulation("cup", 3), config, seed=7)
    rng = np.random.default_rng(0)
    for k in range(1500):
        _script(k, rng, [fused, ref])
        fused.tick()
        duties = ref.tick()
        assert np.array_equal(fused.measured, ref.measured), f"tick {k}: reading"
        assert np.array_equal(fused.last_duties, duties), f"tick {k}: duties"
        assert np.array_equal(fused.sim.data.ctrl, ref.sim.data.ctrl), f"tick {k}: ctrl"
        assert np.array_equal(fused.sim.data.qpos, ref.sim.data.qpos), f"tick {k}: qpos"
    assert fused.controller.watchdog_trips == ref.ctrl.watchdog_trips >= 1
    assert np.array_equal(fused.controller.pid.integral, ref.ctrl.pid.integral)


def test_noise_blocks_hand_out_the_per_reading_stream() -> None:
    """Noise drawn in blocks equals one standard_normal draw per reading, across block
    boundaries and mixed with batched reads."""
    from hiro_driver.sensor_model import NOISE_BLOCK_READINGS

    cal = Calibration.load(default_calibration_path())
    model = PotentiometerModel(cal, SensorParams(), seed=5)
    rng = np.random.default_rng(5)
    for k in range(3 * NOISE_BLOCK_READINGS + 7):
        count = N * (3 if k % 17 == 0 else 1)
        buf, start = model.take_noise(count)
        assert np.array_equal(buf[start : start + count], rng.standard_normal(count)), k


def test_warm_up_compiles_the_signatures_the_tick_uses() -> None:
    """The runner's and the controller's warm-up use the argument types of the real calls, so
    nothing is compiled (or loaded) again in the first control periods."""
    from hiro_driver import kernels

    runner = HandSimRunner(Simulation("cup", 1))
    runner.set_mode(Mode.POSITION)
    for _ in range(30):
        runner.tick()
    runner.controller.update(runner.sim.time + 0.002, runner.measured)
    for name in ("hand_tick", "controller_output", "pot_counts", "counts_to_radians"):
        assert len(getattr(kernels, name).signatures) == 1, (name, getattr(kernels, name).signatures)
