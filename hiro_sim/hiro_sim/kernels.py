"""The simulator's compiled batch: many control ticks in one call (numba; pure, no ROS).

``sim_ticks`` loops, entirely compiled: the driver's fused control period
(``hiro_driver.kernels.hand_tick``: sensors, calibration, PID, motor mixing into ``data.ctrl``),
the rail's move toward its goal (``Simulation.advance``'s arithmetic), MuJoCo's C ``mj_step``
called by address on the ``MjModel``/``MjData`` addresses, the success detector's observation
(object position, quaternion, hinge angle) at its sample times, for Python to feed to the
detector afterwards, and the published streams' snapshots (``log_snapshot``).  Per tick it does
exactly what ``HandSimRunner.tick`` does one call at a time, in the same order and with the
same float expressions, so the trajectory is bit-identical (``test/test_batch.py``).

It stops (returns) where Python must act: at the watchdog deadline (before the tick whose
``plan`` would trip it), after the tick that reaches a caller's stop time, when another thread
has work for the stepping thread, when a log is full, or after ``n_max`` ticks.

**Operands.**  The batch takes six structures, each built by the object that owns the state:
``SimBuffers`` (``Simulation.batch_buffers``: views of MuJoCo's data and the indices into it),
``ControlBuffers`` (``HandController.batch_buffers``), ``SensorBuffers`` and ``BatchLogs``
(``HandSimRunner``'s potentiometers, calibration and logs), ``BatchPlan`` (this call's times and
actions) and the noise stream.  The column layouts of the logs (``OBS_*``, ``SNAP_*``) are
derived here, once, from ``NUM_JOINTS`` and named field widths.

**Cache.**  ``mj_step`` is passed as an address (``hiro_sim.batch.MJ_STEP_ADDRESS``, called
through the ``call_step`` intrinsic), so numba can cache the compiled loop.  The loop calls the
driver's kernels, whose machine code numba links into this module's cached code; numba stamps
a cache entry with its own file's hash only, so ``sim_ticks`` is compiled with
``hiro_driver.jit.njit_nogil(calls=(hiro_driver.kernels, hiro_driver.controller))``: its
stamp covers this file, ``hiro_driver/kernels.py``, ``hiro_driver/controller.py`` (the layout
of ``ControlBuffers``) and ``hiro_driver/jit.py``, and an edit of any of them recompiles it on
the next first call (``hiro_driver/test/test_kernels.py`` checks the mechanism).  The other
kernels here call only this file's functions and keep numba's own stamp.
"""

from __future__ import annotations

from itertools import accumulate
from typing import Any, NamedTuple

import numpy as np
from llvmlite import ir
from numba.core import types
from numba.extending import intrinsic

import hiro_driver.controller
import hiro_driver.kernels
from hiro_driver.controller import ControlBuffers
from hiro_driver.jit import njit, njit_nogil
from hiro_driver.kernels import TICK_MEASURED, clip_scalar, hand_tick
from hiro_msgs_py.joints import NUM_JOINTS

__all__ = [
    "OBS_COLUMNS",
    "OBS_HINGE",
    "OBS_POS",
    "OBS_QUAT",
    "OBS_TIME",
    "SNAP_COLUMNS",
    "SNAP_EFFORT",
    "SNAP_MASK",
    "SNAP_MEASURED",
    "SNAP_POSE",
    "SNAP_RAIL",
    "SNAP_TIME",
    "SNAP_VELOCITY",
    "BatchLogs",
    "BatchPlan",
    "ControlBuffers",
    "SensorBuffers",
    "SimBuffers",
    "Snapshot",
    "call_step",
    "log_snapshot",
    "read_snapshot",
    "sim_ticks",
]


def _offsets(*widths: int) -> tuple[int, ...]:
    """Start column of each field of the given widths, then the total width."""
    return (0, *accumulate(widths))


POSITION_WIDTH, QUAT_WIDTH = 3, 4
"""A position (x y z, m) and a quaternion (w x y z)."""

OBS_TIME, OBS_POS, OBS_QUAT, OBS_HINGE, OBS_COLUMNS = _offsets(1, POSITION_WIDTH, QUAT_WIDTH, 1)
"""Columns of the detector's observation log: time (s), the object's position (m) and
quaternion, the hinge angle (rad; 0 without a hinge)."""

RAIL_WIDTH = 2
"""The rail carriage's position (m) and velocity (m/s)."""

(SNAP_TIME, SNAP_MASK, SNAP_MEASURED, SNAP_VELOCITY, SNAP_EFFORT, SNAP_RAIL, SNAP_POSE, SNAP_COLUMNS) = _offsets(
    1, 1, NUM_JOINTS, NUM_JOINTS, NUM_JOINTS, RAIL_WIDTH, POSITION_WIDTH + QUAT_WIDTH
)
"""Columns of the snapshot log (``log_snapshot``): time (s); the bit mask of the streams due
(bit ``s`` = column ``s`` of the schedule); the calibrated readings (rad, the tick's
``TICK_MEASURED``), joint velocities (rad/s) and actuator efforts (N*m, ``qfrc_actuator``) in
the canonical order; the rail's position and velocity; the task object's pose x y z (m) and
quat w x y z (to ``SNAP_COLUMNS``): what the simulator's fixed-rate messages say."""


class Snapshot:
    """One snapshot row read by name (``read_snapshot``), each field converted only when asked
    for (the publish thread reads just the streams a row says are due): the stamp (ns,
    simulated), the due mask, the readings, velocities and efforts as float64 bytes (``(15,)``,
    canonical order), the rail's (position, velocity) and the object's pose x y z w x y z."""

    __slots__ = ("row",)

    def __init__(self, row: np.ndarray) -> None:
        self.row = row

    @property
    def stamp_ns(self) -> int:
        return int(round(float(self.row[SNAP_TIME]) * 1e9))

    @property
    def mask(self) -> int:
        return int(self.row[SNAP_MASK])

    @property
    def measured(self) -> bytes:
        return bytes(self.row[SNAP_MEASURED : SNAP_MEASURED + NUM_JOINTS].tobytes())

    @property
    def velocity(self) -> bytes:
        return bytes(self.row[SNAP_VELOCITY : SNAP_VELOCITY + NUM_JOINTS].tobytes())

    @property
    def effort(self) -> bytes:
        return bytes(self.row[SNAP_EFFORT : SNAP_EFFORT + NUM_JOINTS].tobytes())

    @property
    def rail(self) -> tuple[float, float]:
        return float(self.row[SNAP_RAIL]), float(self.row[SNAP_RAIL + 1])

    @property
    def pose(self) -> list[float]:
        return [float(v) for v in self.row[SNAP_POSE:SNAP_COLUMNS]]


def read_snapshot(row: np.ndarray) -> Snapshot:
    """A ``(SNAP_COLUMNS,)`` row of the snapshot log by name (pure Python, the publish side)."""
    return Snapshot(row)


class SimBuffers(NamedTuple):
    """What the batch reads and writes of one ``Simulation`` (``Simulation.batch_buffers``):
    views of its ``MjData`` (valid until the task's model is reloaded) and indices into them."""

    model_address: int
    """Address of the C ``mjModel``."""
    data_address: int
    """Address of the C ``mjData``."""
    timestep: float
    """Physics step, s."""
    qpos: np.ndarray
    qvel: np.ndarray
    qfrc_actuator: np.ndarray
    ctrl: np.ndarray
    xpos: np.ndarray
    xquat: np.ndarray
    joint_qpos: np.ndarray
    """``(15,)`` the joints' ``qpos`` addresses, canonical order."""
    joint_qvel: np.ndarray
    """``(15,)`` the joints' ``qvel`` addresses."""
    motor_ctrl: np.ndarray
    """Where the motor duties go (``MOTOR_NAMES`` order): the motors' slice of ``ctrl`` (a view;
    ``Simulation.motor_command_buffer``, which must be direct for the batch)."""
    motor_block: np.ndarray
    """``(2, 15)`` the motors' deadband rows (``hiro_driver.kernels.DEADBAND``...)."""
    rail_actuator: int
    rail_qpos: int
    rail_qvel: int
    object_body: int
    hinge_qpos: int
    """``qpos`` address of the task's hinge; -1: none."""
    rail_goal: float
    """Where the rail carriage is going, m."""
    next_detect: float
    """Simulated time of the detector's next sample, s."""


class SensorBuffers(NamedTuple):
    """The potentiometers' and the calibration's operands (``HandSimRunner``'s)."""

    mount: np.ndarray
    """``(3, 15)`` the pots' true mounting (``MOUNT_*`` rows)."""
    calibration: np.ndarray
    """``(3, 15)`` the calibration the readings are converted with."""
    noise_counts: float
    """Noise RMS, ADC counts (0: none)."""
    adc_max: float
    """Largest ADC count."""


class BatchLogs(NamedTuple):
    """Where the batch writes (``HandSimRunner``'s buffers)."""

    tick: np.ndarray
    """``(3, 15)`` the last tick's ``hand_tick`` rows (``TICK_*``)."""
    obs: np.ndarray
    """``(rows, OBS_COLUMNS)`` the detector's observations."""
    snap: np.ndarray
    """``(rows, SNAP_COLUMNS)`` the streams' snapshots."""
    schedule: np.ndarray
    """``(2, streams)`` each stream's next due time and period, s (due times updated)."""
    interrupt: np.ndarray
    """``(1,)`` int64: non-zero = another thread has work; the batch returns (read each tick)."""


class BatchPlan(NamedTuple):
    """One call's ticks, stop times and controller actions (``HandSimRunner.run_ticks``)."""

    n_max: int
    """Most ticks to run."""
    steps_per_tick: int
    """Physics steps per control tick."""
    t0: float
    """Simulated time now (== ``data.time``), s."""
    first_action: int
    """Tick 0's action (``ACTION_*``, ``HandController.plan`` at ``t0``)."""
    first_dt: float
    """Tick 0's PID time step, s."""
    action: int
    """The later ticks' action (``HandController.steady_plan``)."""
    watch: bool
    """Stop before a tick at which the watchdog would trip."""
    stop_a: float
    eps_a: float
    stop_b: float
    eps_b: float
    """Stop after the tick at which ``t + eps_a >= stop_a`` or ``t + eps_b >= stop_b``."""
    noise_start: int
    """Index of tick 0's first standard normal in the noise buffer."""
    noise_stride: int
    """Normals per tick (0: the same, unused, every tick)."""
    rail_max_move: float
    """The rail's largest move per tick, m."""
    detect_period: float
    """Time between the detector's samples, s."""


@njit
def log_snapshot(t: float, sim: SimBuffers, logs: BatchLogs, n_snap: int, measured: np.ndarray) -> int:
    """After a control tick ending at simulated time ``t``: every stream ``s`` whose due time
    ``logs.schedule[0, s]`` has come (``t + 1e-9 >= due``) is due, and its due time moves on by
    its period ``schedule[1, s]``; if any is due, write row ``logs.snap[n_snap]`` (``SNAP_*``
    columns; ``measured``: the tick's reading) and return ``n_snap + 1``, else ``n_snap``."""
    schedule = logs.schedule
    mask = 0
    for s in range(schedule.shape[1]):
        if t + 1e-9 >= schedule[0, s]:
            schedule[0, s] += schedule[1, s]
            mask |= 1 << s
    if mask == 0:
        return n_snap
    row = logs.snap[n_snap]
    row[SNAP_TIME] = t
    row[SNAP_MASK] = mask
    for i in range(measured.shape[0]):
        j = sim.joint_qvel[i]
        row[SNAP_MEASURED + i] = measured[i]
        row[SNAP_VELOCITY + i] = sim.qvel[j]
        row[SNAP_EFFORT + i] = sim.qfrc_actuator[j]
    row[SNAP_RAIL] = sim.qpos[sim.rail_qpos]
    row[SNAP_RAIL + 1] = sim.qvel[sim.rail_qvel]
    _log_pose(row, SNAP_POSE, sim)
    return n_snap + 1


@njit
def _log_pose(row: np.ndarray, at: int, sim: SimBuffers) -> None:
    """The task object's position and quaternion into ``row[at:at + 7]``."""
    body = sim.object_body
    for i in range(POSITION_WIDTH):
        row[at + i] = sim.xpos[body, i]
    for i in range(QUAT_WIDTH):
        row[at + POSITION_WIDTH + i] = sim.xquat[body, i]


Fields = tuple[Any, ...]
"""A NamedTuple's fields as a plain tuple (``tuple(buffers)``)."""


@intrinsic
def call_step(typingctx, fn, a, b):  # type: ignore[no-untyped-def]
    """Call the C function at address ``fn`` as ``void fn(void *a, void *b)`` (addresses as
    integers): how ``sim_ticks`` calls MuJoCo's ``mj_step`` and stays cacheable."""
    sig = types.void(types.intp, types.intp, types.intp)

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        i8p = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [i8p, i8p])
        f = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(f, [builder.inttoptr(args[1], i8p), builder.inttoptr(args[2], i8p)])
        return context.get_dummy_value()

    return sig, codegen


@njit_nogil(calls=(hiro_driver.kernels, hiro_driver.controller))
def sim_ticks(
    step_fn: int,
    sim_fields: Fields,
    control_fields: Fields,
    sensor_fields: Fields,
    plan_fields: Fields,
    noise: np.ndarray,
    logs_fields: Fields,
) -> tuple[int, int, int, float, float]:
    """The fields of a ``SimBuffers``, ``ControlBuffers``, ``SensorBuffers``, ``BatchPlan`` and
    ``BatchLogs`` as plain tuples (``tuple(buffers)``: numba's dispatcher types a plain tuple
    in C, a NamedTuple field by field in Python, several microseconds per call) and the noise
    stream (standard normals).

    Up to ``plan.n_max`` control ticks from simulated time ``plan.t0``, each: ``hand_tick``
    -> the rail's move toward ``sim.rail_goal`` (at most ``plan.rail_max_move``, into
    ``ctrl[rail_actuator]``) -> ``plan.steps_per_tick`` calls of ``step_fn(model, data)``
    (MuJoCo's ``mj_step``, ``batch.MJ_STEP_ADDRESS``; ``t += timestep`` each) -> at the detector's
    sample times (``t >= next_detect - 1e-9``) one ``logs.obs`` row of the object ->
    ``log_snapshot``.

    Tick 0 uses ``plan.first_action``/``first_dt``; later ticks ``plan.action`` with ``dt`` =
    time since the previous tick, and when ``plan.watch`` stop before a tick at which
    ``t - control.last_command > control.command_timeout``.  After each tick, stop at the plan's
    stop times, when ``logs.interrupt[0]`` is non-zero, or when a log is full.  Runs without the
    GIL (``nogil``): other Python threads run meanwhile.

    Returns ``(ticks done, observations logged, snapshots logged, start time of the last tick,
    time)``; ``Simulation.feed_detector`` takes the observations (and the next sample time).
    """
    sim, control = SimBuffers(*sim_fields), ControlBuffers(*control_fields)
    sensor, plan, logs = SensorBuffers(*sensor_fields), BatchPlan(*plan_fields), BatchLogs(*logs_fields)
    t = plan.t0
    t_start = t
    next_detect = sim.next_detect
    done = 0
    n_obs = 0
    n_snap = 0
    tick = logs.tick
    obs = logs.obs
    measured = tick[TICK_MEASURED]
    ctrl = sim.ctrl
    for j in range(plan.n_max):
        if j == 0:
            a, dt = plan.first_action, plan.first_dt
        else:
            if plan.watch and t - control.last_command > control.command_timeout:
                break
            a, dt = plan.action, t - t_start
        t_start = t
        hand_tick(
            sim.qpos,
            sim.joint_qpos,
            sensor.mount,
            noise,
            plan.noise_start + plan.noise_stride * j,
            sensor.noise_counts,
            sensor.adc_max,
            sensor.calibration,
            a,
            control.targets,
            control.pwm,
            dt,
            control.pid_max_duty,
            control.gains,
            control.pid_state,
            control.max_duty,
            sim.motor_block,
            tick,
            control.last_measured,
            sim.motor_ctrl,
        )
        target = ctrl[sim.rail_actuator]
        if target != sim.rail_goal:
            target += clip_scalar(sim.rail_goal - target, -plan.rail_max_move, plan.rail_max_move)
            ctrl[sim.rail_actuator] = target
        for _ in range(plan.steps_per_tick):
            call_step(step_fn, sim.model_address, sim.data_address)  # type: ignore[call-arg]
            t = t + sim.timestep
        done += 1
        if t >= next_detect - 1e-9:
            next_detect = t + plan.detect_period
            row = obs[n_obs]
            row[OBS_TIME] = t
            _log_pose(row, OBS_POS, sim)
            row[OBS_HINGE] = sim.qpos[sim.hinge_qpos] if sim.hinge_qpos >= 0 else 0.0
            n_obs += 1
        n_snap = log_snapshot(t, sim, logs, n_snap, measured)
        if n_obs == obs.shape[0] or n_snap == logs.snap.shape[0]:
            break
        if t + plan.eps_a >= plan.stop_a or t + plan.eps_b >= plan.stop_b or logs.interrupt[0] != 0:
            break
    return done, n_obs, n_snap, t_start, t
