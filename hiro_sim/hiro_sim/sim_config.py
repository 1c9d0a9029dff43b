"""Parameters of the ``sim`` node (pure).  Defaults live in ``config/sim.yaml``."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Final

from hiro_driver.calibration import Calibration
from hiro_driver.controller import ControllerConfig
from hiro_driver.driver_config import DriverConfig, controller_config_from
from hiro_driver.errors import ConfigError
from hiro_msgs_py.validation import require_positive
from hiro_sim.errors import SimConfigError
from hiro_sim.tasks import TASKS

TIME_MODES: Final[tuple[str, ...]] = ("realtime", "fast", "stepped", "lockstep")
"""``realtime``: simulated time follows the wall clock (times ``real_time_factor``);
``fast``: as fast as the CPU allows; ``stepped``: only when ``sim/step`` asks; ``lockstep``:
as ``stepped``, and every camera frame waits for its answer (``hiro_sim.lockstep``)."""


_DRIVER: Final = DriverConfig()


@dataclass(frozen=True)
class SimConfig:
    task: str = "cup"
    seed: int = 1
    time_mode: str = "realtime"
    real_time_factor: float = 1.0
    control_rate_hz: float = 500.0
    publish_rate_hz: float = 200.0
    aux_rate_hz: float = 50.0
    camera_rate_hz: float = 15.0
    camera_thread: bool = True
    clock_rate_hz: float = 100.0
    fast_batch_max_s: float = 0.004
    diagnostics_rate_hz: float = 1.0
    rail_max_speed_mps: float = 0.05
    sensor_noise_counts: float = 1.0
    calibration_file: str = ""
    # The controller: the driver's own parameters (same meaning, the driver's defaults).
    pid_preset: str = _DRIVER.pid_preset
    kp: list[float] = field(default_factory=lambda: list(_DRIVER.kp))
    ki: list[float] = field(default_factory=lambda: list(_DRIVER.ki))
    kd: list[float] = field(default_factory=lambda: list(_DRIVER.kd))
    integral_limit: list[float] = field(default_factory=lambda: list(_DRIVER.integral_limit))
    max_duty: float = _DRIVER.max_duty
    command_timeout_s: float = _DRIVER.command_timeout_s
    position_watchdog_action: str = _DRIVER.position_watchdog_action
    pwm_watchdog_action: str = _DRIVER.pwm_watchdog_action
    frame_id: str = ""
    lockstep_timeout_s: float = 10.0

    def __post_init__(self) -> None:
        if self.task not in TASKS:
            raise SimConfigError(f"task must be one of {sorted(TASKS)}, got {self.task!r}")
        if self.time_mode not in TIME_MODES:
            raise SimConfigError(f"time_mode must be one of {TIME_MODES}, got {self.time_mode!r}")
        if not 0 <= self.seed < 2**32:
            raise SimConfigError(f"seed must be in [0, 2^32), got {self.seed}")
        for name in (
            "real_time_factor",
            "control_rate_hz",
            "publish_rate_hz",
            "aux_rate_hz",
            "clock_rate_hz",
            "fast_batch_max_s",
            "diagnostics_rate_hz",
            "rail_max_speed_mps",
            "command_timeout_s",
            "lockstep_timeout_s",
        ):
            require_positive(name, getattr(self, name), SimConfigError)
        if self.time_mode == "lockstep" and self.camera_rate_hz == 0:
            raise SimConfigError("time_mode 'lockstep' waits at every camera frame: camera_rate_hz must not be 0")
        if self.camera_rate_hz != 0 and not 1.0 <= self.camera_rate_hz <= 60.0:
            raise SimConfigError(
                f"camera_rate_hz must be 0 (off) or in [1, 60] (the paper: 15-30), got {self.camera_rate_hz}"
            )
        if self.publish_rate_hz > self.control_rate_hz:
            raise SimConfigError(
                f"publish_rate_hz ({self.publish_rate_hz}) must not exceed control_rate_hz ({self.control_rate_hz})"
            )
        if self.sensor_noise_counts < 0:
            raise SimConfigError(f"sensor_noise_counts must be >= 0, got {self.sensor_noise_counts}")
        try:  # the driver's own checks of the controller parameters
            self.controller_config()
        except ConfigError as err:
            raise SimConfigError(str(err)) from err
        if self.calibration_file:  # refused before the model is built, with the file's reason
            try:
                Calibration.load(self.calibration_file)
            except ConfigError as err:
                raise SimConfigError(str(err)) from err

    def controller_config(self) -> ControllerConfig:
        """The driver's ControllerConfig built from these parameters."""
        return controller_config_from(self)

    def physics_steps_per_tick(self, timestep: float) -> int:
        """Physics steps per control period (SimConfigError if not a whole number >= 1)."""
        ratio = 1.0 / (self.control_rate_hz * timestep)
        n = int(round(ratio))
        if n < 1 or abs(ratio - n) > 1e-6:
            raise SimConfigError(
                f"control period 1/{self.control_rate_hz} s must be a whole number of physics steps of {timestep} s"
            )
        return n
