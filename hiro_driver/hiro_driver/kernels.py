"""The compiled per-control-period arithmetic of the hand (numba ``@njit``; pure, no ROS).

One implementation, used by the driver and by the simulator:

* ``pot_counts`` -- potentiometer + ADC: counts from angles, noise, 12-bit quantisation
  (``sensor_model.PotentiometerModel``);
* ``counts_to_radians`` -- the calibration (``calibration.Calibration.to_radians``);
* ``pid_kernel`` -- the joint PID (``pid.JointPid``);
* ``controller_output`` -- the PID or raw duties, clipped (``controller.HandController.update``);
* ``motor_commands`` -- joint duties to the 15 motor duties (the firmware's left/right MCP
  mixing) and the motors' deadband (``plant.apply_deadband``);
* ``hand_tick`` -- all of the above fused, for one control period of a simulated hand: true
  angles in, motor duties out (one compiled call per tick).

Each kernel loops over the joints doing, per joint, the element-wise operations of the plain
numpy formulation in the same order, so the results are the same numbers (IEEE arithmetic, no
fast-math, no fused multiply-add); the simulator's ``test/test_fast_paths.py`` keeps the numpy
formulations and checks equality with ``==``.

The kernels call only each other, so numba's cache stamp (a hash of this file) covers them;
a kernel of another package that calls them names this module in ``jit.njit(calls=...)`` so
that an edit here recompiles it too (``jit.py`` says how; the simulator's compiled batch is
one).  Where the cache goes: ``jit.py``.
"""

from __future__ import annotations

import math

import numpy as np

from hiro_driver.jit import njit
from hiro_msgs_py.joints import NUM_JOINTS

# Actions of ``controller_output`` / ``hand_tick`` (chosen by HandController.plan in Python).
ACTION_ZERO = 0
"""Duties 0 (DISARMED, TEACH, watchdog ``zero``, first update after a mode switch)."""
ACTION_PID = 1
"""POSITION: the PID drives the joints to their targets."""
ACTION_PWM = 2
"""PWM: the commanded raw duties."""

# Rows of the parameter blocks ((rows, n) float64, C order).
MOUNT_OFFSET, MOUNT_SIGN, MOUNT_SCALE = 0, 1, 2
"""Rows of a mounting / calibration block: offset (counts), sign (+-1), scale (rad/count)."""
GAIN_KP, GAIN_KI, GAIN_KD, GAIN_I_MAX = 0, 1, 2, 3
"""Rows of the PID gain block: kp, ki, kd, integral bound (rad s)."""
STATE_INTEGRAL, STATE_PREV_ERROR = 0, 1
"""Rows of the PID state block: integral (rad s), previous error (rad, NaN = none)."""
DEADBAND, ONE_MINUS_DEADBAND = 0, 1
"""Rows of the motor block: deadband (duty) and 1 - deadband."""
TICK_Q_TRUE, TICK_MEASURED, TICK_DUTIES = 0, 1, 2
"""Rows of ``hand_tick``'s output block: true angle, calibrated reading (rad), joint duty."""


@njit
def clip_scalar(x: float, lo: float, hi: float) -> float:
    """``np.clip`` of one value (NaN stays NaN)."""
    if x < lo:
        return lo
    if x > hi:
        return hi
    return x


@njit
def pot_counts(
    q: np.ndarray, mount: np.ndarray, noise: np.ndarray, k: int, noise_counts: float, adc_max: float, out: np.ndarray
) -> None:
    """Raw ADC counts (as float) of the angles ``q`` (rad, flat: readings of ``n`` joints one
    after the other, ``n = mount.shape[1]``) into ``out`` (same size).

    ``round(offset + sign * q / scale + noise_counts * noise[k + j])`` clipped to
    ``[0, adc_max]``; ``noise`` (standard normals) is read only when ``noise_counts > 0``.
    """
    n = mount.shape[1]
    for j in range(q.shape[0]):
        i = j % n
        c = mount[MOUNT_OFFSET, i] + mount[MOUNT_SIGN, i] * q[j] / mount[MOUNT_SCALE, i]
        if noise_counts > 0.0:
            c = c + noise_counts * noise[k + j]
        out[j] = clip_scalar(np.rint(c), 0.0, adc_max)


@njit
def counts_to_radians(adc: np.ndarray, cal: np.ndarray, out: np.ndarray) -> None:
    """``sign * (adc - offset) * scale`` into ``out`` (rad); ``adc`` flat like ``pot_counts``'
    ``q``."""
    n = cal.shape[1]
    for j in range(adc.shape[0]):
        i = j % n
        out[j] = cal[MOUNT_SIGN, i] * (adc[j] - cal[MOUNT_OFFSET, i]) * cal[MOUNT_SCALE, i]


@njit
def pid_kernel(
    q_m: np.ndarray, q_d: np.ndarray, dt: float, max_duty: float, gains: np.ndarray, state: np.ndarray, out: np.ndarray
) -> None:
    """One step of ``n`` joint PIDs (``hiro_driver.pid`` states the law), in place.

    ``q_m``, ``q_d``: ``(n,)`` measured and desired angle, rad; ``dt`` > 0 s; ``gains``:
    ``(4, n)`` (``GAIN_*`` rows); ``state``: ``(2, n)`` (``STATE_*`` rows), updated;
    ``out``: ``(n,)`` duty in ``[-max_duty, max_duty]``, written.  A joint whose error is not
    finite gets duty 0 and its memory is cleared.
    """
    for i in range(q_m.shape[0]):
        kp, ki, kd = gains[GAIN_KP, i], gains[GAIN_KI, i], gains[GAIN_KD, i]
        i_max = gains[GAIN_I_MAX, i]
        e = q_m[i] - q_d[i]
        bad = not math.isfinite(e)
        if bad:
            e = 0.0
        prev = state[STATE_PREV_ERROR, i]
        de = (e - prev) / dt if math.isfinite(prev) else 0.0
        integral = state[STATE_INTEGRAL, i]
        trial = integral + e * dt
        duty = -(kp * e + ki * trial + kd * de)
        # Conditional integration: keep the old integral where the output saturates and the
        # error keeps pushing it further out (d(duty)/d(I) = -ki: duty and -e share sign).
        winding = abs(duty) > max_duty and ((duty > 0.0 and e < 0.0) or (duty < 0.0 and e > 0.0))
        integral = clip_scalar(integral if winding else trial, -i_max, i_max)
        if bad:
            out[i] = 0.0
            state[STATE_INTEGRAL, i] = 0.0
            state[STATE_PREV_ERROR, i] = math.nan
        else:
            out[i] = clip_scalar(-(kp * e + ki * integral + kd * de), -max_duty, max_duty)
            state[STATE_INTEGRAL, i] = integral
            state[STATE_PREV_ERROR, i] = e


@njit
def controller_output(
    action: int,
    q: np.ndarray,
    targets: np.ndarray,
    pwm: np.ndarray,
    dt: float,
    pid_max_duty: float,
    gains: np.ndarray,
    state: np.ndarray,
    max_duty: float,
    out: np.ndarray,
) -> None:
    """The controller's duties for ``action`` (``ACTION_*``) into ``out``: the PID's (POSITION)
    or ``pwm``, each non-finite duty replaced by 0, clipped to ``+-max_duty``; or zeros."""
    n = q.shape[0]
    if action == ACTION_PID:
        pid_kernel(q, targets, dt, pid_max_duty, gains, state, out)
    elif action == ACTION_PWM:
        for i in range(n):
            out[i] = pwm[i]
    else:
        for i in range(n):
            out[i] = 0.0
        return
    for i in range(n):
        x = out[i]
        out[i] = clip_scalar(x if math.isfinite(x) else 0.0, -max_duty, max_duty)


@njit
def motor_commands(u: np.ndarray, motor: np.ndarray, out: np.ndarray) -> None:
    """Joint duties ``(15,)`` (roll, pitch, pip per finger) -> motor duties (left, right, pip
    per finger) after the deadband, into ``out``.

    ``left = pitch + roll``, ``right = pitch - roll`` (duties clipped to [-1, 1] before and
    after mixing), then ``sign(m) * max(|m| - d, 0) / (1 - d)`` per motor (``motor``: the
    ``DEADBAND``/``ONE_MINUS_DEADBAND`` rows).  As in the matrix product it replaces, a NaN
    duty makes every motor duty NaN.
    """
    n = u.shape[0]
    has_nan = False
    for i in range(n):
        if math.isnan(u[i]):
            has_nan = True
    for f in range(n // 3):
        roll = clip_scalar(u[3 * f], -1.0, 1.0)
        pitch = clip_scalar(u[3 * f + 1], -1.0, 1.0)
        out[3 * f] = pitch + roll
        out[3 * f + 1] = pitch - roll
        out[3 * f + 2] = clip_scalar(u[3 * f + 2], -1.0, 1.0)
    for i in range(n):
        m = math.nan if has_nan else clip_scalar(out[i], -1.0, 1.0)
        mag = abs(m) - motor[DEADBAND, i]
        if mag < 0.0:
            mag = 0.0
        mag = mag / motor[ONE_MINUS_DEADBAND, i]
        out[i] = math.copysign(mag, m)


@njit
def hand_tick(
    qpos: np.ndarray,
    qpos_index: np.ndarray,
    mount: np.ndarray,
    noise: np.ndarray,
    k: int,
    noise_counts: float,
    adc_max: float,
    cal: np.ndarray,
    action: int,
    targets: np.ndarray,
    pwm: np.ndarray,
    dt: float,
    pid_max_duty: float,
    gains: np.ndarray,
    state: np.ndarray,
    max_duty: float,
    motor: np.ndarray,
    tick: np.ndarray,
    last_measured: np.ndarray,
    motor_out: np.ndarray,
) -> None:
    """One simulated control period before the physics step, fused:

    ``q = qpos[qpos_index]`` (the true angles, gathered from a state vector) -> ``pot_counts``
    -> ``counts_to_radians`` (the reading, also into ``last_measured``) -> ``controller_output``
    -> ``motor_commands`` into ``motor_out`` (the motors' commands: the simulator passes its
    motor actuators' controls).  ``tick``: ``(3, n)`` output (``TICK_*`` rows).
    """
    n = qpos_index.shape[0]
    q_true = tick[TICK_Q_TRUE]
    measured = tick[TICK_MEASURED]
    duties = tick[TICK_DUTIES]
    for i in range(n):
        q_true[i] = qpos[qpos_index[i]]
    pot_counts(q_true, mount, noise, k, noise_counts, adc_max, measured)
    counts_to_radians(measured, cal, measured)
    for i in range(n):
        last_measured[i] = measured[i]
    controller_output(action, measured, targets, pwm, dt, pid_max_duty, gains, state, max_duty, duties)
    motor_commands(duties, motor, motor_out)


_warmed = False


def warm_up() -> None:
    """Compile (or load from the cache) every kernel the driver calls, once per process.

    Called when a calibration or a controller is built, so that the first reading or control
    period after start-up or a mode switch does not wait for numba (a cached load takes ~0.1-0.3 s, a first compile
    seconds).  Arguments have the types the callers pass (float64 C arrays, Python scalars)."""
    global _warmed
    if _warmed:
        return
    n = NUM_JOINTS
    q, out = np.zeros(n), np.zeros(n)
    block3, gains, state = np.ones((3, n)), np.zeros((4, n)), np.zeros((2, n))
    pot_counts(q, block3, np.zeros(n), 0, 1.0, 4095.0, out)
    counts_to_radians(q, block3, out)
    pid_kernel(q, q, 0.002, 1.0, gains, state, out)
    controller_output(ACTION_PID, q, q, q, 0.002, 1.0, gains, state, 1.0, out)
    motor_commands(q, np.ones((2, n)) * 0.5, out)
    _warmed = True
