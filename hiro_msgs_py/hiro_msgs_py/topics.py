"""Default topic and service names.

All names are relative so that a namespace (``--ros-args -r __ns:=/left_hand``) moves the
whole hand; ``/diagnostics`` and ``/clock`` are absolute because ROS tools expect them there.
"""

from __future__ import annotations

from typing import Final

# Hand state and commands (driver and simulator share these exactly).
JOINT_STATES: Final = "joint_states"  # sensor_msgs/JointState, 15 actuated joints, radians
JOINT_COMMAND: Final = "joint_command"  # sensor_msgs/JointState, position targets for the PID
JOINT_STEP: Final = "joint_step"  # hiro_interfaces/JointStep, the BC policy's 15 binary steps
PWM_COMMAND: Final = "pwm_command"  # std_msgs/Float64MultiArray, 15 duties in [-1, 1], PWM mode
DIAGNOSTICS: Final = "/diagnostics"  # diagnostic_msgs/DiagnosticArray
CLOCK: Final = "/clock"  # rosgraph_msgs/Clock, published by the simulator

# Kinematics.
FINGERTIP_POSES: Final = "fingertip_poses"  # geometry_msgs/PoseArray, palm frame
FINGERTIP_MARKERS: Final = "fingertip_markers"  # visualization_msgs/MarkerArray

# Camera and rail (the paper's behaviour-cloning set-up).
CAMERA_IMAGE: Final = "camera/image_raw"  # sensor_msgs/Image, rgb8, 160 x 320
CAMERA_INFO: Final = "camera/camera_info"  # sensor_msgs/CameraInfo
RAIL_COMMAND: Final = "rail/command"  # std_msgs/Float64, carriage height target, metres
RAIL_STATE: Final = "rail/state"  # sensor_msgs/JointState, one prismatic joint named "rail"

# Services.
SET_MODE: Final = "set_mode"  # hiro_interfaces/SetMode
FORWARD_KINEMATICS: Final = "forward_kinematics"  # hiro_interfaces/ForwardKinematics
INVERSE_KINEMATICS: Final = "inverse_kinematics"  # hiro_interfaces/InverseKinematics
SELECT_TASK: Final = "select_task"  # hiro_interfaces/SelectTask (simulator)
TASK_STATUS: Final = "task_status"  # hiro_interfaces/GetTaskStatus (simulator)
START_EPISODE: Final = "recorder/start_episode"  # hiro_interfaces/StartEpisode
STOP_EPISODE: Final = "recorder/stop_episode"  # hiro_interfaces/StopEpisode
DISCARD_EPISODE: Final = "recorder/discard_episode"  # std_srvs/Trigger

# Frames.
PALM_FRAME: Final = "hiro_palm"
CAMERA_FRAME: Final = "hiro_camera_optical"
RAIL_JOINT_NAME: Final = "rail"

# Simulation only: the virtual wearer's finger positions (TEACH mode) and the task object's
# ground-truth pose (what a human demonstrator sees).
WEARER_TARGETS: Final = "wearer/joint_targets"  # sensor_msgs/JointState, radians
TASK_OBJECT_POSE: Final = "task/object_pose"  # geometry_msgs/PoseStamped, world frame
WORLD_FRAME: Final = "world"
