"""The compiled multi-tick batch (``HandSimRunner.run_ticks``, ``hiro_sim.kernels``) against
ticking one period at a time: the same numbers, exactly (``==``, not ``isclose``)."""

from __future__ import annotations

import math
import os
import types

import numpy as np
import pytest
from test_fast_paths import PID_CONFIGS, _script

from hiro_driver.controller import ControllerConfig, Mode
from hiro_msgs_py.joints import NUM_JOINTS
from hiro_sim.errors import SimError
from hiro_sim.scripted_grasp import scripted_cup_grasp
from hiro_sim.sim_runner import BATCH_MAX_TICKS, KEEP_ALIVE_PERIOD_S, HandSimRunner
from hiro_sim.simulation import Simulation

TICKS = 1500
EVENTS = sorted({0, 600, 800, 1000, 1200, *range(0, 500, 5), *range(800, 1000, 10)})
"""The ticks at which ``_script`` sends something (a batch must end before each)."""


def _same_state(a: HandSimRunner, b: HandSimRunner, where: str) -> None:
    da, db = a.sim.data, b.sim.data
    assert da.time == db.time, where
    for field in ("qpos", "qvel", "act", "ctrl", "qacc_warmstart", "xpos", "xquat"):
        assert np.array_equal(getattr(da, field), getattr(db, field)), f"{where}: {field}"
    assert np.array_equal(a.measured, b.measured), f"{where}: reading"
    assert np.array_equal(a.last_duties, b.last_duties), f"{where}: duties"
    assert np.array_equal(a.controller.pid.state_block, b.controller.pid.state_block, equal_nan=True), (
        f"{where}: PID state"
    )
    assert np.array_equal(a.controller._last_measured, b.controller._last_measured), where
    ca, cb = a.controller, b.controller
    assert (ca._last_update, ca.watchdog_trips, ca.watchdog_active) == (
        cb._last_update,
        cb.watchdog_trips,
        cb.watchdog_active,
    ), f"{where}: controller"
    assert a.ticks == b.ticks, where
    assert a.sim._next_detect == b.sim._next_detect, where
    assert a.sim._detector == b.sim._detector, f"{where}: detector state"
    assert a.sim.task_status() == b.sim.task_status(), f"{where}: detector status"


def _same_noise_stream(a: HandSimRunner, b: HandSimRunner) -> None:
    """Both generators are at the same place of the normal stream."""
    count = 3 * NUM_JOINTS
    (ba, ka), (bb, kb) = a.pots.take_noise(count), b.pots.take_noise(count)
    assert np.array_equal(ba[ka : ka + count], bb[kb : kb + count])


@pytest.mark.parametrize(
    "config",
    [
        ControllerConfig(),
        ControllerConfig(pid=PID_CONFIGS[1], max_duty=1.0),
        ControllerConfig(pid=PID_CONFIGS[2], max_duty=0.3, position_watchdog_action="zero"),
    ],
)
def test_batched_ticks_equal_single_ticks_through_every_mode(config) -> None:
    """1500 ticks of the trajectory script (POSITION with targets, a step then silence so the
    watchdog trips, PWM, TEACH with the glove, POSITION again), with the rail moving: one
    runner ticks one by one, the other runs batches between the script's commands; after each
    batch the whole state is the same."""
    single = HandSimRunner(Simulation("cup", 3), config, seed=7)
    batched = HandSimRunner(Simulation("cup", 3), config, seed=7)
    rng = np.random.default_rng(0)
    for r in (single, batched):
        r.sim.set_rail_target(0.3)
    sizes = []
    k = 0
    while k < TICKS:
        _script(k, rng, [single, batched])
        stop = next((e for e in EVENTS if e > k), TICKS)
        for _ in range(k, stop):
            single.tick()
        while batched.ticks < stop:
            sizes.append(batched.run_ticks(stop - batched.ticks))
        k = stop
        _same_state(single, batched, f"tick {k}")
    _same_noise_stream(single, batched)
    assert single.controller.watchdog_trips >= 1
    # Batches really were long (and ended early at the watchdog deadline).
    assert max(sizes) == BATCH_MAX_TICKS and len(sizes) > len(EVENTS)


def test_batch_stops_at_the_callers_times_like_a_loop_checking_between_ticks() -> None:
    single = HandSimRunner(Simulation("cup", 2), seed=1)
    batched = HandSimRunner(Simulation("cup", 2), seed=1)
    for r in (single, batched):
        r.set_mode(Mode.POSITION)
    stop = single.sim.time + 0.0111
    while True:
        single.tick()
        if single.sim.time + 1e-9 >= stop:
            break
    assert batched.run_ticks(100, stop, 1e-9) == single.ticks == 6
    _same_state(single, batched, "stop a")
    stop_b = single.sim.time + 0.005
    while single.sim.time + 0.001 < stop_b:
        single.tick()
    while batched.sim.time + 0.001 < stop_b:
        batched.run_ticks(100, math.inf, 0.0, stop_b, 0.001)
    _same_state(single, batched, "stop b")
    assert batched.run_ticks(0) == 0
    _same_state(single, batched, "n_max 0")
    _same_noise_stream(single, batched)


def _run_for_one_by_one(self: HandSimRunner, seconds: float, *, keep_alive: bool = True) -> None:
    """``run_for`` as it was before batches: ``tick()`` one period at a time."""
    end = self.sim.time + seconds - 1e-9
    next_send = self.sim.time
    while self.sim.time < end:
        if keep_alive and self.sim.time >= next_send:
            next_send += KEEP_ALIVE_PERIOD_S
            self.resend_command()
        self.tick()


def test_batched_run_for_grasps_the_cup_exactly_like_single_ticks() -> None:
    """The scripted cup grasp (rail down, hook, lift, hold: the detector sees the cup rise
    and succeed) through the batched ``run_for`` and through a tick-by-tick copy of it."""
    single = HandSimRunner(Simulation("cup", 4), seed=2)
    single.run_for = types.MethodType(_run_for_one_by_one, single)  # type: ignore[method-assign]
    batched = HandSimRunner(Simulation("cup", 4), seed=2)
    status_s, lift_s = scripted_cup_grasp(single)
    status_b, lift_b = scripted_cup_grasp(batched)
    assert status_s.success and status_s == status_b and lift_s == lift_b
    _same_state(single, batched, "after the grasp")
    _same_noise_stream(single, batched)
    assert batched.sim.warnings() == single.sim.warnings() == {}


def test_a_mujoco_reset_inside_a_batch_is_an_error(tmp_path, monkeypatch) -> None:
    """MuJoCo resets the data on bad accelerations (a warning, not an exception): the batch
    notices the time went wrong and raises instead of going on silently."""
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warning to ./MUJOCO_LOG.TXT
    runner = HandSimRunner(Simulation("cup", 1), seed=1)
    runner.set_mode(Mode.POSITION)
    runner.run_ticks(10)
    runner.sim.data.qvel[:] = 1e300  # blows up the next step
    with pytest.raises(SimError, match="reset the simulation"):
        runner.run_ticks(10)
    assert "mjWARN_BADQVEL" in runner.sim.warnings()


def test_the_warm_up_compiles_the_signature_the_batches_use() -> None:
    """``HandSimRunner.__init__`` loads ``sim_ticks`` with the argument types of real batches
    (noise on and off, every action), so no batch waits for numba."""
    from hiro_sim import kernels

    for noise in (1.0, 0.0):
        runner = HandSimRunner(Simulation("cup", 1), noise_counts=noise)
        runner.run_ticks(5)
        runner.set_mode(Mode.POSITION)
        runner.run_ticks(40)
        runner.set_mode(Mode.PWM)
        runner.run_ticks(5)
    assert len(kernels.sim_ticks.signatures) == 1, kernels.sim_ticks.signatures


PERIODS = (0.005, 0.02, 0.01)
"""Stream periods for the snapshot tests: 200 Hz (2.5 control ticks: due at alternately 2 and 3
ticks), 50 Hz and 100 Hz, like the ``sim`` node's joint_states, rail/pose and /clock."""


def _reference_snapshot(runner: HandSimRunner, due: list[float]) -> list[float] | None:
    """After a ``tick()``: what a loop checking the schedule after each tick would publish,
    read through the Python API (``None`` when no stream is due)."""
    sim, mask = runner.sim, 0
    for s, period in enumerate(PERIODS):
        if sim.time + 1e-9 >= due[s]:
            due[s] += period
            mask |= 1 << s
    if not mask:
        return None
    return [
        sim.time,
        float(mask),
        *runner.measured,
        *sim.joint_velocities(),
        *sim.joint_efforts(),
        *sim.rail_position_velocity(),
        *sim.object_pose_list(),
    ]


@pytest.mark.parametrize("compiled", [True, False], ids=["compiled", "uncompiled-fallback"])
def test_batches_log_each_due_stream_like_a_loop_checking_after_every_tick(compiled) -> None:
    """The snapshots ``run_ticks`` logs (``schedule`` / ``snapshots``): a row at exactly the
    ticks where a stream came due, the right streams in its mask, and the numbers the Python
    API gives after that tick (``==``); batches are not cut at the due times.  Also through the
    uncompiled path (motors not contiguous in ``data.ctrl``)."""
    single = HandSimRunner(Simulation("cup", 3), seed=5)
    batched = HandSimRunner(Simulation("cup", 3), seed=5)
    if not compiled:
        batched.sim._motor_ctrl = None  # motor_command_buffer -> (buffer, direct=False)
    rng = np.random.default_rng(1)
    for r in (single, batched):
        r.sim.set_rail_target(0.3)
    t0 = single.sim.time
    due = [t0] * len(PERIODS)
    batched.schedule = np.array([[t0] * len(PERIODS), list(PERIODS)])
    expected: list[list[float]] = []
    logged: list[np.ndarray] = []
    sizes = []
    k = 0
    while k < 900:
        _script(k, rng, [single, batched])
        stop = next((e for e in EVENTS if e > k), 900)
        for _ in range(k, stop):
            single.tick()
            row = _reference_snapshot(single, due)
            if row is not None:
                expected.append(row)
        while batched.ticks < stop:
            sizes.append(batched.run_ticks(stop - batched.ticks))
            logged.append(batched.snapshots[: batched.n_snapshots].copy())
        k = stop
        _same_state(single, batched, f"tick {k}")
    rows = np.concatenate(logged)
    assert rows.shape == (len(expected), 56)
    assert np.array_equal(rows, np.array(expected))
    assert np.array_equal(batched.schedule[0], due)
    masks = rows[:, 1].astype(int)
    for bit, period in enumerate(PERIODS):  # the reference itself is not degenerate
        assert abs(np.count_nonzero(masks & (1 << bit)) - 900 * 0.002 / period) <= 1
    assert max(sizes) > 3  # not cut at every 200 Hz publish time


def test_a_snapshot_row_read_by_name() -> None:
    """``read_snapshot`` reads the columns in the order the 56-column layout documents."""
    from hiro_sim.kernels import read_snapshot

    row = np.arange(56, dtype=np.float64)
    row[0], row[1] = 1.25, 5.0
    snap = read_snapshot(row)
    assert (snap.stamp_ns, snap.mask) == (1_250_000_000, 5)
    for field, start in ((snap.measured, 2), (snap.velocity, 17), (snap.effort, 32)):
        assert np.array_equal(np.frombuffer(field), np.arange(start, start + 15))
    assert snap.rail == (47.0, 48.0) and snap.pose == list(range(49, 56))


def test_no_schedule_logs_nothing() -> None:
    runner = HandSimRunner(Simulation("cup", 1), seed=1)
    assert runner.run_ticks(30) == 30 and runner.n_snapshots == 0


def test_the_batch_cache_is_stamped_with_the_driver_modules_it_compiles_in() -> None:
    """``sim_ticks`` links the driver's kernels into its cached code: its cache stamp covers
    their files (``hiro_driver.jit.KernelCache``), so editing them recompiles the batch."""
    from hiro_driver import controller, jit
    from hiro_driver import kernels as driver_kernels
    from hiro_sim import kernels

    files = {os.path.realpath(f) for f in kernels.sim_ticks._cache.source_files}
    assert files == {os.path.realpath(m.__file__) for m in (kernels, jit, driver_kernels, controller)}
