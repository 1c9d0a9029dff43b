"""Parameters of the ``driver`` node (pure).  Defaults live in ``config/driver.yaml``."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from hiro_driver.controller import ControllerConfig
from hiro_driver.errors import ConfigError
from hiro_driver.limits import JointLimits, default_limits
from hiro_driver.link import LinkConfig
from hiro_driver.pid import PidConfig
from hiro_driver.pid_presets import DEFAULT_PRESET, load_preset
from hiro_msgs_py.validation import require_positive

CONTROLLER_PARAMETERS: tuple[str, ...] = (
    "pid_preset",
    "kp",
    "ki",
    "kd",
    "integral_limit",
    "max_duty",
    "command_timeout_s",
    "position_watchdog_action",
    "pwm_watchdog_action",
)
"""The driver's parameters that configure the HandController; the simulator's ``sim`` node takes
the same parameters with the same defaults, read from the driver's installed YAML."""


def controller_config_from(params: Any) -> ControllerConfig:
    """The HandController's config from any object with the CONTROLLER_PARAMETERS as attributes
    (DriverConfig, the simulator's SimConfig): the PID preset ``pid_preset`` (a name of
    ``pid_presets.PRESETS`` or a file), with ``kp``, ``ki``, ``kd``, ``integral_limit`` replacing
    its values where given (non-empty, in the preset's units).  PidConfig and ControllerConfig
    validate the values (ConfigError naming the parameter)."""
    preset = load_preset(params.pid_preset)
    limit = list(params.integral_limit)
    if len(limit) > 1:
        raise ConfigError(f"integral_limit must be empty (the preset's) or one value, got {limit}")
    kp, ki, kd, integral_limit = preset.si_gains(
        list(params.kp), list(params.ki), list(params.kd), limit[0] if limit else None
    )
    return ControllerConfig(
        pid=PidConfig(kp, ki, kd, params.max_duty, integral_limit),
        max_duty=params.max_duty,
        command_timeout_s=params.command_timeout_s,
        position_watchdog_action=params.position_watchdog_action,
        pwm_watchdog_action=params.pwm_watchdog_action,
    )


def installed_controller_defaults() -> dict[str, object]:
    """The controller parameters' defaults from the installed ``share/hiro_driver/config/driver.yaml``."""
    from hiro_msgs_py.node_utils import load_defaults

    params = load_defaults("hiro_driver", "driver.yaml", "driver")
    return {name: params[name] for name in CONTROLLER_PARAMETERS}


@dataclass(frozen=True)
class DriverConfig:
    port: str = "/dev/ttyACM0"
    baud: int = 1_000_000
    link_timeout_s: float = 0.25
    reconnect_initial_s: float = 0.1
    reconnect_max_s: float = 2.0
    firmware_watchdog_ms: int = 100
    control_rate_hz: float = 400.0
    publish_rate_hz: float = 200.0
    diagnostics_rate_hz: float = 1.0
    velocity_cutoff_hz: float = 15.0
    calibration_file: str = ""
    pid_preset: str = DEFAULT_PRESET
    kp: list[float] = field(default_factory=list)
    ki: list[float] = field(default_factory=list)
    kd: list[float] = field(default_factory=list)
    integral_limit: list[float] = field(default_factory=list)
    max_duty: float = 1.0
    joint_lower: list[float] = field(default_factory=list)
    joint_upper: list[float] = field(default_factory=list)
    command_timeout_s: float = 0.05
    position_watchdog_action: str = "hold"
    pwm_watchdog_action: str = "zero"
    frame_id: str = ""
    thread_priority: int = 0

    def __post_init__(self) -> None:
        if not self.port:
            raise ConfigError("port must not be empty")
        if self.baud <= 0:
            raise ConfigError(f"baud must be > 0, got {self.baud}")
        for name in (
            "link_timeout_s",
            "reconnect_initial_s",
            "reconnect_max_s",
            "control_rate_hz",
            "publish_rate_hz",
            "diagnostics_rate_hz",
            "velocity_cutoff_hz",
            "command_timeout_s",
        ):
            require_positive(name, getattr(self, name), ConfigError)
        if self.publish_rate_hz > self.control_rate_hz:
            raise ConfigError(
                f"publish_rate_hz ({self.publish_rate_hz}) must not exceed control_rate_hz ({self.control_rate_hz})"
            )
        if not 10 <= self.firmware_watchdog_ms <= 60_000:
            raise ConfigError(f"firmware_watchdog_ms must be in 10..60000, got {self.firmware_watchdog_ms}")
        if not 0 <= self.thread_priority <= 99:
            raise ConfigError(f"thread_priority must be in 0..99, got {self.thread_priority}")
        if bool(self.joint_lower) != bool(self.joint_upper):
            raise ConfigError("give both joint_lower and joint_upper, or neither")
        self.controller_config()  # validates gains, max_duty, integral_limit, watchdog actions

    def limits(self) -> JointLimits:
        if self.joint_lower:
            return JointLimits.from_sequences(self.joint_lower, self.joint_upper)
        return default_limits()

    def controller_config(self) -> ControllerConfig:
        return controller_config_from(self)

    def link_config(self) -> LinkConfig:
        return LinkConfig(
            link_timeout_s=self.link_timeout_s,
            reconnect_initial_s=self.reconnect_initial_s,
            reconnect_max_s=self.reconnect_max_s,
            watchdog_ms=self.firmware_watchdog_ms,
            velocity_cutoff_hz=self.velocity_cutoff_hz,
            thread_priority=self.thread_priority,
        )
