"""hiro_bc: behaviour cloning for the HIRO Hand (paper, Sec. "Visual Imitation Learning").

Pure modules (no rclpy): ``preprocessing`` (the one image pipeline), ``episode_reader``,
``labels``, ``dataset``, ``model``, ``checkpoint``, ``metrics``, ``training``, ``policy_core``,
``closed_loop``, ``synthetic``.  ``policy_node`` is the ROS glue of ``ros2 run hiro_bc policy``.
The simulator's runner of ``closed_loop`` is ``ros2 run hiro_sim closed_loop``.
"""

from hiro_bc.errors import (
    BcError,
    CheckpointError,
    DatasetError,
    EpisodeError,
    PolicyOutputError,
    PreprocessingMismatch,
)

__all__ = ["BcError", "CheckpointError", "DatasetError", "EpisodeError", "PolicyOutputError", "PreprocessingMismatch"]
