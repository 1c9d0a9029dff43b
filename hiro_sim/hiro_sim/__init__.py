"""hiro_sim: a MuJoCo model of the HIRO Hand on its rail, behind the driver's ROS interface.

Pure modules (no rclpy): ``model_builder`` (MJCF generated from hiro_kinematics' hand
description), ``actuation`` (PWM duty -> wire -> joint torque), ``task_scenes`` (the paper's
objects and their randomisation), ``success`` (per-task success detectors), ``simulation``
(the physics core).  ``sim_node`` is the thin ROS glue of the ``sim`` executable.
"""

import os as _os

# MuJoCo picks its OpenGL back-end when it is first imported: default to EGL (works headless
# with Mesa's software renderer); set MUJOCO_GL=osmesa before importing to override.
_os.environ.setdefault("MUJOCO_GL", "egl")
