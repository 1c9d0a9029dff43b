"""The in-process baselines of ``bench_sim.py``'s physics step rate (figure 1), no ROS: bare
``mj_step`` loops on the cup scene (at rest from the keyframe, or replaying the motor commands of
a settled hold, compiled), the pure core (``HandSimRunner``, one tick per call or compiled
batches), and MuJoCo's Newton iterations per step in each.  Import it after ``MUJOCO_GL`` is set.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Callable
from typing import Any

import mujoco
import numpy as np

SETTLE_S = 10.0
"""The in-process baselines with the controller run this much simulated time before they are
timed, so they measure the steady hold the node is measured in (after its warm-up), not the
first seconds after the keyframe."""


@functools.cache
def _settled_runner(timestep: float | None = None) -> object:
    """A ``HandSimRunner`` on the cup scene in POSITION, after ``SETTLE_S`` of holding (no
    commands: the watchdog trips and holds, as in the node); one per timestep, reused (each
    round goes on holding where the previous one stopped)."""
    from hiro_driver.controller import Mode
    from hiro_sim.sim_runner import BATCH_MAX_TICKS, HandSimRunner
    from hiro_sim.simulation import Simulation

    sim = Simulation("cup", 1)
    if timestep is not None:
        sim.model.opt.timestep = timestep
    runner = HandSimRunner(sim)
    runner.set_mode(Mode.POSITION)
    while sim.time < SETTLE_S:
        runner.run_ticks(BATCH_MAX_TICKS)
    return runner


def bare_step_rate(seconds: float, timestep: float | None = None) -> float:
    from hiro_sim.simulation import load_model

    model = load_model("scene_cup.xml")
    if timestep is not None:
        model.opt.timestep = timestep
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_step(model, data, nstep=100)
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        mujoco.mj_step(model, data, nstep=100)
        n += 100
    return n / (time.perf_counter() - t0)


def runner_step_rate(seconds: float, timestep: float | None = None, batched: bool = False) -> float:
    """``HandSimRunner`` alone: ``tick()`` one period at a time, or (``batched``)
    ``run_ticks`` (compiled batches of up to ``BATCH_MAX_TICKS``), physics steps per second."""
    runner: Any = _settled_runner(timestep)
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        if batched:
            done = 0
            while done < 50:
                done += runner.run_ticks(50 - done)
        else:
            for _ in range(50):
                runner.tick()
        n += 50 * runner.steps_per_tick
    return n / (time.perf_counter() - t0)


@functools.cache
def _replay_commands(ticks: int) -> tuple[mujoco.MjModel, mujoco.MjData, np.ndarray]:
    """(model, start state, ``(ticks, nu)`` motor commands) of a settled runner holding."""
    runner: Any = _settled_runner()
    m, d = runner.sim.model, runner.sim.data
    start = mujoco.MjData(m)
    mujoco.mj_copyData(start, m, d)
    commands = np.empty((ticks, m.nu))
    for i in range(ticks):
        runner.tick()
        commands[i] = d.ctrl
    return m, start, commands


@functools.cache
def _replay_kernel() -> Callable[..., None]:
    """A compiled loop: for each row, ``ctrl[:] = row`` then MuJoCo's C ``mj_step`` (called by
    address, as the simulator's batches call it): no Python between steps, like the bare
    loop's ``mj_step(..., nstep=100)``."""
    from hiro_driver.jit import njit
    from hiro_sim.kernels import call_step

    @njit
    def replay(step_fn: int, m_addr: int, d_addr: int, commands: np.ndarray, ctrl: np.ndarray) -> None:
        for i in range(commands.shape[0]):
            for j in range(commands.shape[1]):
                ctrl[j] = commands[i, j]
            call_step(step_fn, m_addr, d_addr)  # type: ignore[call-arg]

    return replay  # type: ignore[no-any-return]


def replay_step_rate(seconds: float, ticks: int = 4000) -> float:
    """A bare ``mj_step`` loop that replays the motor commands the pure core produced while
    holding (after ``SETTLE_S``; same start state, same ``data.ctrl`` every step; compiled, no
    Python per step): the physics of the same controlled motion with no control code.
    MuJoCo's solver works harder when the commands change every step (the PID on noisy
    readings: ~3 Newton iterations per step instead of 1 for the hand at rest) than in the
    bare loop at rest (constant commands), so this is the baseline for the node in POSITION."""
    from hiro_sim.batch import MJ_STEP_ADDRESS

    m, start, commands = _replay_commands(ticks)
    replay = mujoco.MjData(m)
    kernel = _replay_kernel()
    mujoco.mj_copyData(replay, m, start)
    kernel(MJ_STEP_ADDRESS, m._address, replay._address, commands[:2], replay.ctrl)  # compile
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        mujoco.mj_copyData(replay, m, start)
        kernel(MJ_STEP_ADDRESS, m._address, replay._address, commands, replay.ctrl)
        n += ticks
    return n / (time.perf_counter() - t0)


def solver_iterations(steps: int = 1000) -> tuple[float, float]:
    """Mean Newton iterations per physics step: (bare loop at rest, replay of the hold)."""
    from hiro_sim.simulation import load_model

    model = load_model("scene_cup.xml")
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    rest = 0
    for _ in range(steps):
        mujoco.mj_step(model, data)
        rest += int(data.solver_niter[0])
    m, start, commands = _replay_commands(4000)
    replay = mujoco.MjData(m)
    mujoco.mj_copyData(replay, m, start)
    held = 0
    for row in commands[:steps]:
        replay.ctrl[:] = row
        mujoco.mj_step(m, replay)
        held += int(replay.solver_niter[0])
    return rest / steps, held / steps
