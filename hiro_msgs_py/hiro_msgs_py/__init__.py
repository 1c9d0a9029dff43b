"""hiro_msgs_py: the shared vocabulary of the HIRO Hand packages.

Pure modules (no rclpy): ``joints`` (names, order, units), ``topics``, ``qos``, ``tasks``,
``joint_order``, ``image_codec``, ``errors``, ``ros_isolation`` (loopback discovery and a
reserved ROS domain for tests, benchmarks and the demo), ``launch`` (start and stop installed
executables).  ``conversions`` converts ROS messages and so imports the message packages;
``node_utils`` holds the small rclpy helpers every node shares; ``cli`` is the ``hiro`` command.
"""

from hiro_msgs_py.errors import HiroError, ImageFormatError, JointNameError, JointValueError
from hiro_msgs_py.joints import FINGER_NAMES, JOINT_INDEX, JOINT_NAMES, JOINT_STEP_RAD, NUM_JOINTS
from hiro_msgs_py.tasks import BC_TASKS, PAPER_BC_SUCCESS

__all__ = [
    "BC_TASKS",
    "FINGER_NAMES",
    "JOINT_INDEX",
    "JOINT_NAMES",
    "JOINT_STEP_RAD",
    "NUM_JOINTS",
    "PAPER_BC_SUCCESS",
    "HiroError",
    "ImageFormatError",
    "JointNameError",
    "JointValueError",
]
