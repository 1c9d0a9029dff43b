"""The simulated hand behind the driver's controller (pure: no ROS).

``HandSimRunner`` is what the ``sim`` node drives: the physics (``Simulation``), the driver's
own ``HandController`` (mode state machine, PID, watchdog) and the driver's potentiometer
model (``PotentiometerModel`` + ``Calibration``).  One ``tick()`` is one control period:

    measured = calibration.to_radians(pots.read(q_true))    # noise + 12-bit quantisation
    duties   = controller.update(sim_time, measured)        # exactly what the driver runs
    sim.step(duties, physics_steps_per_tick)

fused: the controller's mode/watchdog logic (``HandController.plan``) in Python, then one
compiled call (``hiro_driver.kernels.hand_tick``: the same sensor, calibration, PID and motor
kernels the driver and ``Simulation.step`` run) that writes the motor commands into MuJoCo's
``data.ctrl``, then ``Simulation.advance`` (rail, ``mj_step``, success detector).  ``run_ticks``
runs many ticks in one compiled call (``hiro_sim.kernels.sim_ticks``) on the owners' public
structures: ``Simulation.batch_buffers``, ``HandController.batch_buffers`` and this runner's
sensors and logs.

In TEACH the controller outputs zero duties (motors passive) and the glove actuators pull
the joints to the wearer's targets (``set_wearer_targets``).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from hiro_driver.calibration import Calibration, default_calibration_path
from hiro_driver.controller import ControllerConfig, HandController, Mode
from hiro_driver.kernels import TICK_DUTIES, TICK_MEASURED, hand_tick
from hiro_driver.limits import default_limits
from hiro_driver.sensor_model import PotentiometerModel, SensorParams
from hiro_msgs_py.joint_order import require_shape
from hiro_msgs_py.joints import NUM_JOINTS
from hiro_sim.batch import MJ_STEP_ADDRESS
from hiro_sim.errors import SimError
from hiro_sim.kernels import (
    OBS_COLUMNS,
    SNAP_COLUMNS,
    BatchLogs,
    BatchPlan,
    SensorBuffers,
    SimBuffers,
    log_snapshot,
    sim_ticks,
)
from hiro_sim.simulation import DETECTOR_PERIOD_S, Simulation

BATCH_MAX_TICKS = 128
"""Most control ticks one compiled ``run_ticks`` call runs (~6-8 ms of wall time here)."""

KEEP_ALIVE_PERIOD_S = 0.01
"""``run_for`` re-sends the command at 100 Hz (simulated), like a streaming client."""


class HandSimRunner:
    """Simulation + controller + sensors, advanced one control period at a time."""

    def __init__(
        self,
        sim: Simulation,
        controller_config: ControllerConfig | None = None,
        *,
        control_rate_hz: float = 500.0,
        calibration: Calibration | None = None,
        noise_counts: float = 1.0,
        seed: int | None = 0,
    ) -> None:
        self.sim = sim
        self.controller = HandController(controller_config or ControllerConfig(), default_limits())
        self.calibration = calibration or Calibration.load(default_calibration_path())
        self.pots = PotentiometerModel(
            self.calibration, SensorParams(noise_counts=noise_counts, adc_bits=_adc_bits(self.calibration)), seed=seed
        )
        ratio = 1.0 / (control_rate_hz * sim.timestep)
        self.steps_per_tick = max(1, int(round(ratio)))
        if abs(ratio - self.steps_per_tick) > 1e-6:
            raise ValueError(
                f"control period 1/{control_rate_hz} s is not a whole number of physics steps of {sim.timestep} s"
            )
        self.control_period = self.steps_per_tick * sim.timestep
        self.wearer_targets = np.full(NUM_JOINTS, np.nan)
        self.ticks = 0
        self._q_true = np.empty(NUM_JOINTS)
        # hand_tick's output rows (true angles, reading, duties) and its fixed operands.
        self._tick_block = np.zeros((3, NUM_JOINTS))
        self._sensor = SensorBuffers(
            self.pots.mount_block, self.calibration.block, self.pots.noise_counts, self.pots.adc_max
        )
        self._measured = self._read()
        self._obs = np.zeros((BATCH_MAX_TICKS + 1, OBS_COLUMNS))
        self.interrupt = np.zeros(1, dtype=np.int64)
        """``run_ticks`` stops after the tick during which ``interrupt[0]`` became non-zero
        (another thread has work for the stepping thread; the ``sim`` node's inbox sets it)."""
        self.schedule = np.zeros((2, 0))
        """``(2, streams)``: each stream's next due time and period (simulated s).  After
        every tick of ``run_ticks``, the streams that are due are logged in ``snapshots``
        (``hiro_sim.kernels.log_snapshot``); none by default.  The ``sim`` node's
        fixed-rate messages are its streams."""
        self.snapshots = np.zeros((BATCH_MAX_TICKS, SNAP_COLUMNS))
        """Rows ``[:n_snapshots]``: the snapshots of the last ``run_ticks`` (``SNAP_*``
        columns of ``hiro_sim.kernels``), oldest first; valid until the next call."""
        self.n_snapshots = 0
        self._buffers: SimBuffers | None = None
        self._buffers_of: object = None
        self._warm_up()

    def _warm_up(self) -> None:
        """Load (or compile) ``hand_tick`` for this runner's argument types now, on copies, so
        the first tick does not wait for numba."""
        b, c, s = self._sim_buffers(), self.controller.batch_buffers(), self._sensor
        motor_out, _ = self.sim.motor_command_buffer()
        hand_tick(
            b.qpos.copy(),
            b.joint_qpos.copy(),
            s.mount,
            np.zeros(NUM_JOINTS),
            0,
            1.0,
            s.adc_max,
            s.calibration,
            1,
            np.zeros(NUM_JOINTS),
            np.zeros(NUM_JOINTS),
            0.002,
            1.0,
            c.gains,
            c.pid_state.copy(),
            c.max_duty,
            b.motor_block,
            self._tick_block.copy(),
            np.zeros(NUM_JOINTS),
            motor_out.copy(),
        )
        # run_ticks with n_max = 0: compiles it with the real types, touches nothing.
        self.run_ticks(0)

    def _sim_buffers(self) -> SimBuffers:
        """``sim.batch_buffers()``, taken again only when the simulation loaded another model
        (its views and indices change only then): what ``tick`` reads of it (not its rail
        goal and detector time, which ``run_ticks`` takes fresh)."""
        if self._buffers is None or self._buffers_of is not self.sim.data:
            self._buffers, self._buffers_of = self.sim.batch_buffers(), self.sim.data
        return self._buffers

    # ---------------------------------------------------------------------- sensors
    def _read(self) -> np.ndarray:
        # == calibration.to_radians(pots.read(q)): read_float skips the uint16 round trip.
        q = self.sim.joint_positions(out=self._q_true)
        return self.calibration.to_radians(self.pots.read_float(q))

    @property
    def measured(self) -> np.ndarray:
        """``(15,)`` the potentiometer reading of the last tick, calibrated, rad (a copy)."""
        return self._measured.copy()

    @property
    def last_duties(self) -> np.ndarray:
        """``(15,)`` the joint duties the controller gave in the last tick (a copy)."""
        return self._tick_block[TICK_DUTIES].copy()

    # ------------------------------------------------------------------------- modes
    @property
    def mode(self) -> Mode:
        return self.controller.mode

    def set_mode(self, mode: int) -> None:
        """Switch the controller's mode (raises CommandRejected like the driver).

        Entering TEACH starts the glove at the current pose, so the fingers stay put until the
        wearer moves them."""
        self.controller.set_mode(mode, self.sim.time, self._measured)
        if self.controller.mode is Mode.TEACH:
            self.wearer_targets = self.sim.joint_positions()
            self.sim.set_glove(True, self.wearer_targets)
        else:
            self.sim.set_glove(False)

    def set_wearer_targets(self, targets: npt.ArrayLike) -> None:
        """The wearer's finger angles, ``(15,)`` rad, NaN = keep; used only in TEACH."""
        t = require_shape(targets, field="wearer targets")
        lo, hi = self.controller.limits.lower, self.controller.limits.upper
        t = np.where(np.isfinite(t), np.clip(t, lo, hi), np.nan)
        self.wearer_targets = np.where(np.isfinite(t), t, self.wearer_targets)
        if self.controller.mode is Mode.TEACH:
            self.sim.set_glove(True, self.wearer_targets)

    # -------------------------------------------------------------------------- time
    def tick(self) -> None:
        """Advance one control period (``controller.update`` + ``sim.step`` of the reading,
        fused; the same numbers)."""
        sim, ctrl, pots, s = self.sim, self.controller, self.pots, self._sensor
        action, dt = ctrl.plan(sim.time)
        noise, k = pots.take_noise(NUM_JOINTS) if pots.noise_counts > 0 else (self._q_true, 0)
        motor_out, direct = sim.motor_command_buffer()
        b, c = self._sim_buffers(), ctrl.batch_buffers()
        hand_tick(
            b.qpos,
            b.joint_qpos,
            s.mount,
            noise,
            k,
            s.noise_counts,
            s.adc_max,
            s.calibration,
            action,
            c.targets,
            c.pwm,
            dt,
            c.pid_max_duty,
            c.gains,
            c.pid_state,
            c.max_duty,
            b.motor_block,
            self._tick_block,
            c.last_measured,
            motor_out,
        )
        if not direct:
            sim.apply_motor_buffer()
        self._measured = self._tick_block[TICK_MEASURED]
        sim.advance(self.steps_per_tick)
        self.ticks += 1

    def run_ticks(
        self, n_max: int, stop_a: float = math.inf, eps_a: float = 0.0, stop_b: float = math.inf, eps_b: float = 0.0
    ) -> int:
        """Up to ``n_max`` ticks in one compiled call (``hiro_sim.kernels.sim_ticks``): the same
        numbers as ``n`` calls of ``tick()``.  Stops early after the tick at which
        ``sim.time + eps_a >= stop_a`` or ``sim.time + eps_b >= stop_b`` (what a caller's
        loop checks between ticks), after the tick during which ``interrupt[0]`` became
        non-zero, and before a tick at which the watchdog would trip (the next call's first
        tick trips it, in ``plan``).  Returns the number of ticks run
        (>= 1 when ``n_max`` >= 1).  The streams of ``schedule`` that came due meanwhile are
        in ``snapshots[:n_snapshots]`` (one row per tick at which any was due)."""
        sim, ctrl, pots = self.sim, self.controller, self.pots
        if not sim.motor_command_buffer()[1] and n_max > 0:  # motors not contiguous: no compiled path
            done = self.n_snapshots = 0
            while done < min(n_max, BATCH_MAX_TICKS):
                self.tick()
                done += 1
                self.n_snapshots = log_snapshot(
                    sim.time, self._sim_buffers(), self._logs(), self.n_snapshots, self._measured
                )
                if sim.time + eps_a >= stop_a or sim.time + eps_b >= stop_b or self.interrupt[0] != 0:
                    break
            return done
        n_max = min(n_max, BATCH_MAX_TICKS)
        warm = n_max <= 0
        t0 = sim.time
        if warm:  # compile only: plan nothing, step nothing
            first_action, first_dt, action, watch = 0, 0.0, 0, False
        else:
            first_action, first_dt = ctrl.plan(t0)
            action, watch = ctrl.steady_plan()
        if pots.noise_counts > 0 and not warm:
            noise, k = pots.take_noise(NUM_JOINTS * n_max)
            stride = NUM_JOINTS
        else:
            noise, k, stride = self._q_true, 0, 0
        rail_max_move = sim.rail_max_speed * sim.timestep * self.steps_per_tick
        plan = BatchPlan(
            n_max,
            self.steps_per_tick,
            t0,
            first_action,
            first_dt,
            action,
            watch,
            stop_a,
            eps_a,
            stop_b,
            eps_b,
            k,
            stride,
            rail_max_move,
            DETECTOR_PERIOD_S,
        )
        done, n_obs, n_snap, t_last, t_end = sim_ticks(
            MJ_STEP_ADDRESS,
            tuple(sim.batch_buffers()),
            tuple(ctrl.batch_buffers()),
            tuple(self._sensor),
            tuple(plan),
            noise,
            tuple(self._logs()),
        )
        self.n_snapshots = n_snap
        if warm:
            return 0
        if stride:
            pots.untake_noise(stride * (n_max - done))
        ctrl.note_planned(t_last)
        self.ticks += done
        self._measured = self._tick_block[TICK_MEASURED]
        if sim.time != t_end:
            # MuJoCo reset the data inside mj_step (bad accelerations): say so, loudly.
            raise SimError(
                f"MuJoCo's time is {sim.time} s after a compiled batch of "
                f"{done} ticks, expected {t_end} s: it reset the simulation "
                f"(warnings: {sim.warnings()})"
            )
        sim.feed_detector(self._obs[:n_obs])
        return int(done)

    def _logs(self) -> BatchLogs:
        return BatchLogs(self._tick_block, self._obs, self.snapshots, self.schedule, self.interrupt)

    def run_for(self, seconds: float, *, keep_alive: bool = True) -> None:
        """Tick for ``seconds`` of simulated time (in compiled batches: ``run_ticks``).
        ``keep_alive`` re-sends the current target/duties at 100 Hz (what a streaming client
        does) so the watchdog stays quiet."""
        end = self.sim.time + seconds - 1e-9
        next_send = self.sim.time
        while self.sim.time < end:
            if keep_alive and self.sim.time >= next_send:
                next_send += KEEP_ALIVE_PERIOD_S
                self.resend_command()
            self.run_ticks(BATCH_MAX_TICKS, end, 0.0, next_send if keep_alive else math.inf)

    def resend_command(self) -> None:
        """Send the current target (POSITION) or duties (PWM) again, now: a streaming
        client's keep-alive, so the watchdog stays quiet.  Nothing in other modes."""
        ctrl = self.controller
        if ctrl.mode is Mode.POSITION:
            ctrl.set_joint_targets(ctrl.targets, self.sim.time)
        elif ctrl.mode is Mode.PWM:
            ctrl.set_pwm(ctrl.pwm, self.sim.time)

    def reseed_noise(self, seed: int) -> None:
        """Restart the potentiometer noise stream from ``seed`` (a lockstep episode then does
        not depend on how much noise the episodes before it drew)."""
        self.pots = PotentiometerModel(self.calibration, self.pots.params, seed=seed)

    def reset(self, task: str | None = None, seed: int = 0) -> None:
        """New episode; the controller keeps its mode, targets restart at the home pose."""
        self.sim.reset(task, seed)
        self._measured = self._read()
        mode = self.controller.mode
        self.controller.set_mode(Mode.DISARMED, self.sim.time, reason="reset")
        self.set_mode(mode)


def _adc_bits(cal: Calibration) -> int:
    bits = getattr(cal, "adc_bits", 12)
    return int(bits) if isinstance(bits, int) else 12
