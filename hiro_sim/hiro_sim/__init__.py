"""hiro_sim: a MuJoCo model of the HIRO Hand on its rail, behind the driver's ROS interface.

Pure modules (no rclpy): ``tasks`` (the registry: one module per task, with its object,
timing, the wearer's synergy and its success detector), ``objects`` (the task objects'
geometry and MJCF), ``hand_mjcf`` / ``scene_mjcf`` / ``model_builder`` (the generated model
files), ``actuation`` (PWM duty -> wire -> joint torque), ``success`` (success detectors),
``simulation`` (the physics core).  ``sim_node`` is the thin ROS glue of the ``sim`` executable.
"""

import os as _os

# MuJoCo picks its OpenGL back-end when it is first imported: default to EGL (works headless
# with Mesa's software renderer); set MUJOCO_GL=osmesa before importing to override.
_os.environ.setdefault("MUJOCO_GL", "egl")

from hiro_sim.errors import ModelBuildError, ModelLoadError, SimConfigError, SimError, TaskError  # noqa: E402

__all__ = ["ModelBuildError", "ModelLoadError", "SimConfigError", "SimError", "TaskError"]
