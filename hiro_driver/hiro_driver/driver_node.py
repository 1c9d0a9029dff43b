"""``driver``: the HIRO Hand's hardware driver node (ROS glue around ``driver_core``).

Publishes ``joint_states`` (15 joints, calibrated rad, velocity estimate) and ``/diagnostics``;
subscribes ``joint_command``, ``joint_step``, ``pwm_command``; serves ``set_mode``.  Serial I/O
and the control loop run in their own threads (``HandDriver``); callbacks only hand commands
over, so nothing blocks the executor.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from hiro_driver.calibration import Calibration, default_calibration_path
from hiro_driver.command_handlers import CommandHandlers
from hiro_driver.driver_config import DriverConfig
from hiro_driver.driver_core import Event, HandDriver
from hiro_driver.link import JointReading
from hiro_driver.mode_service import answer_set_mode
from hiro_driver.protocol import Fault
from hiro_driver.transport import SerialTransport
from hiro_interfaces.msg import JointStep
from hiro_interfaces.srv import SetMode
from hiro_msgs_py import topics
from hiro_msgs_py.conversions import arrays_to_joint_state, diagnostic_array
from hiro_msgs_py.node_utils import create_publisher, create_subscription, declare_config, run_node
from hiro_msgs_py.qos import COMMAND_QOS, DIAGNOSTICS_QOS, STATE_QOS

SWITCH_INTERVAL_S = 0.0005


class DriverNode(Node):
    def __init__(self) -> None:
        super().__init__("driver")
        self.config = declare_config(self, DriverConfig, "hiro_driver", "driver.yaml")
        cal_path = self.config.calibration_file or str(default_calibration_path())
        self.calibration = Calibration.load(cal_path)
        self.core = HandDriver(
            self.config,
            SerialTransport(self.config.port, self.config.baud),
            self.calibration,
            on_state=self._publish_state,
            on_event=self._on_event,
        )
        commands = CommandHandlers(self.core, self.core.controller.rejected, self.get_logger())
        self.state_pub = create_publisher(self, JointState, topics.JOINT_STATES, STATE_QOS)
        self.diag_pub = create_publisher(self, DiagnosticArray, topics.DIAGNOSTICS, DIAGNOSTICS_QOS)
        create_subscription(self, JointState, topics.JOINT_COMMAND, commands.on_joint_command, COMMAND_QOS)
        create_subscription(self, JointStep, topics.JOINT_STEP, commands.on_joint_step, COMMAND_QOS)
        create_subscription(self, Float64MultiArray, topics.PWM_COMMAND, commands.on_pwm, COMMAND_QOS)
        self.create_service(SetMode, topics.SET_MODE, self._on_set_mode)
        self.create_timer(1.0 / self.config.diagnostics_rate_hz, self._publish_diagnostics)
        self.core.start()
        self.get_logger().info(
            f"driver on {self.config.port} @ {self.config.baud} baud, calibration {cal_path}, "
            f"limits from {self.core.controller.limits.source}; DISARMED"
        )

    # ----------------------------------------------------------- publishing
    def _publish_state(self, reading: JointReading) -> None:
        """Called from the control thread at publish_rate_hz."""
        age_ns = int((time.monotonic() - reading.host_time) * 1e9)
        stamp = self.get_clock().now().nanoseconds - age_ns
        msg = arrays_to_joint_state(reading.position, reading.velocity, stamp_ns=stamp, frame_id=self.config.frame_id)
        try:
            self.state_pub.publish(msg)
        except Exception:  # noqa: BLE001 - the context may be shutting down under us
            pass

    def _on_event(self, event: Event) -> None:
        # one call site per severity: rclpy refuses a call site that changes severity
        if event.level == "error":
            self.get_logger().error(event.text)
        elif event.level == "warn":
            self.get_logger().warning(event.text)
        else:
            self.get_logger().info(event.text)

    # ------------------------------------------------------------ commands
    def _on_set_mode(self, request: SetMode.Request, response: SetMode.Response) -> SetMode.Response:
        return answer_set_mode(self.core, request, response, self.get_logger())

    # ---------------------------------------------------------- diagnostics
    def _publish_diagnostics(self) -> None:
        link = self.core.link
        stats = link.stats
        ctrl = self.core.controller
        parser = link.parser.stats
        reading = link.latest()
        rt = np.array(stats.round_trip_s) * 1e3 if stats.round_trip_s else np.array([np.nan])
        periods = np.array(self.core.periods) * 1e3 if self.core.periods else np.array([np.nan])
        faults = 0 if reading is None else reading.faults
        values: dict[str, object] = {
            "port": self.config.port,
            "connected": link.connected,
            "mode": ctrl.mode.name,
            "mode_reason": ctrl.mode_reason,
            "board_mode": "-" if reading is None else reading.board_mode.name,
            "board_faults": ",".join(f.name or "" for f in Fault if f and faults & f) or "none",
            "frames_good": parser.frames,
            "state_frames": stats.state_frames,
            "frames_bad_crc": parser.crc_errors,
            "frames_bad_length": parser.length_errors,
            "bytes_skipped": parser.bytes_skipped,
            "frames_sent": stats.frames_sent,
            "write_timeouts": stats.write_timeouts,
            "reconnects": stats.reconnects,
            "link_losses": stats.losses,
            "board_resets": stats.board_resets,
            "fault_reports": stats.fault_reports,
            "last_fault": stats.last_fault_text,
            "last_loss_reason": stats.last_loss_reason,
            "latency_p50_ms": round(float(np.percentile(rt, 50)), 3),
            "latency_p99_ms": round(float(np.percentile(rt, 99)), 3),
            "control_period_p99_ms": round(float(np.percentile(periods, 99)), 3),
            "control_jitter_p99_ms": round(
                float(np.percentile(np.abs(periods - 1e3 / self.config.control_rate_hz), 99)), 3
            ),
            "joint_states_published": self.core.published,
            "watchdog_trips": ctrl.watchdog_trips,
            "watchdog_active": ctrl.watchdog_active,
            "commands_rejected": sum(ctrl.rejected.values()),
        }
        for reason, n in sorted(ctrl.rejected.items()):
            values[f"rejected_{reason}"] = n
        if not link.connected:
            level, message = (DiagnosticStatus.ERROR, f"board not connected ({stats.last_loss_reason or 'connecting'})")
        elif faults & ~int(Fault.RX_ERROR):
            level, message = DiagnosticStatus.WARN, f"board faults {faults:#06x}"
        else:
            level, message = DiagnosticStatus.OK, f"connected, {ctrl.mode.name}"
        self.diag_pub.publish(
            diagnostic_array(
                f"{self.get_name()}: board link",
                level,
                message,
                values,
                self.get_clock().now().to_msg(),
                hardware_id=self.config.port,
            )
        )

    def destroy_node(self) -> None:
        self.core.stop()  # zero PWM + disarm reach the wire before the port closes
        super().destroy_node()


def main(args: Sequence[str] | None = None) -> int:
    # The reader, control and executor threads share the GIL; with the default 5 ms switch
    # interval a waking control tick or serial read can wait a whole interval.
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    return run_node(DriverNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
