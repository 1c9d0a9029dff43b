"""HIRO Hand kinematics: the hand description, PIP-DIP coupling, FK, IK, workspace and URDF.

Pure modules (no rclpy): ``hand_model``, ``coupling``, ``fk``, ``end_effector``, ``ik``,
``workspace``, ``urdf``.  ROS glue: ``fk_server_node``.
"""

from hiro_kinematics.hand_model import HandModel, load_hand_model

__all__ = ["HandModel", "load_hand_model"]
