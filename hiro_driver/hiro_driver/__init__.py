"""hiro_driver: the HIRO Hand's board protocol, MCU emulator, PID, controller and driver node.

Pure modules (no rclpy): ``pid``, ``controller``, ``limits``, ``plant``, ``sensor_model``,
``calibration``, ``protocol``, ``board``, ``transport``, ``link``, ``driver_config``.
``driver_node`` is the ROS glue; ``emulator`` and ``calibrate`` are executables.
"""

from hiro_driver.errors import CommandRejected, ConfigError, DriverError, LinkError, ProtocolError

__all__ = ["CommandRejected", "ConfigError", "DriverError", "LinkError", "ProtocolError"]
