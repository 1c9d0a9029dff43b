"""The command subscriptions shared by the driver and the simulator (ROS glue).

``joint_command``, ``joint_step`` and ``pwm_command`` mean the same on the real hand and in the
simulator, so one set of callbacks answers for both nodes, as ``mode_service.answer_set_mode``
does for ``set_mode``: the two cannot drift apart in what they accept, how they count a
rejection (``HandController.rejected``, by reason, published in ``/diagnostics``) and what they
log (once per reason).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from hiro_driver.errors import CommandRejected
from hiro_msgs_py.conversions import joint_state_to_arrays, joint_step_to_signed
from hiro_msgs_py.errors import JointNameError, JointValueError
from hiro_msgs_py.joints import NUM_JOINTS


class CommandSink(Protocol):
    """What the handlers command: the driver's core, or ``AtClock`` over the sim's controller."""

    def set_joint_targets(self, positions: npt.ArrayLike, present: npt.ArrayLike) -> None: ...

    def step(self, steps: npt.ArrayLike) -> None: ...

    def set_pwm(self, duties: npt.ArrayLike) -> None: ...


class AtClock:
    """A ``HandController`` commanded at the time ``clock()`` gives (the simulator's time)."""

    def __init__(self, controller: Any, clock: Callable[[], float]) -> None:
        self.controller, self.clock = controller, clock

    def set_joint_targets(self, positions: npt.ArrayLike, present: npt.ArrayLike) -> None:
        self.controller.set_joint_targets(positions, self.clock(), present)

    def step(self, steps: npt.ArrayLike) -> None:
        self.controller.step(steps, self.clock())

    def set_pwm(self, duties: npt.ArrayLike) -> None:
        self.controller.set_pwm(duties, self.clock())


class CommandHandlers:
    """Callbacks of the command topics; a rejected command is counted, logged, and dropped.

    ``sink`` receives the accepted commands, ``rejected`` counts refusals by reason (the
    controller's counter: ``CommandRejected`` raised by the controller counted itself),
    ``logger`` an rclpy logger."""

    def __init__(self, sink: CommandSink, rejected: Counter[str], logger: Any) -> None:
        self.sink, self.rejected, self.logger = sink, rejected, logger
        self._logged: set[str] = set()

    def reject(self, err: Exception, reason: str) -> None:
        """Log a rejection once per reason (``/diagnostics`` counts them all)."""
        if reason not in self._logged:
            self._logged.add(reason)
            self.logger.warning(f"command rejected ({reason}): {err} (further rejections are counted in diagnostics)")

    def count(self, err: Exception, reason: str) -> None:
        """Count and log a rejection the controller did not see."""
        self.rejected[reason] += 1
        self.reject(err, reason)

    def on_joint_command(self, msg: Any) -> bool:
        """``joint_command`` (sensor_msgs/JointState): POSITION targets, a subset allowed.

        Returns False when the message itself is malformed (names, sizes, non-finite values),
        True when it is well formed, applied or refused for the controller's mode or limits
        (the simulator's lockstep gate takes only a well-formed answer as a frame's)."""
        try:
            arrays = joint_state_to_arrays(msg, allow_subset=True)
            self.sink.set_joint_targets(arrays.position, arrays.present)
        except JointNameError as err:
            self.count(err, "unknown_names")
        except JointValueError as err:
            self.count(err, "wrong_shape")
        except CommandRejected as err:
            self.reject(err, err.reason)
            return err.reason != "non_finite"
        else:
            return True
        return False

    def on_joint_step(self, msg: Any) -> bool:
        """``joint_step`` (hiro_interfaces/JointStep): one step per true joint, +1 degree, or
        its ``direction`` (-1 lowers the target: the ternary mode).  Returns False when the
        message is malformed (names, sizes, directions), as ``on_joint_command``."""
        try:
            self.sink.step(joint_step_to_signed(msg))
        except (JointNameError, JointValueError) as err:
            self.count(err, "unknown_names")
            return False
        except CommandRejected as err:
            self.reject(err, err.reason)
        return True

    def on_pwm(self, msg: Any) -> None:
        """``pwm_command`` (std_msgs/Float64MultiArray): NUM_JOINTS joint-space duties."""
        if len(msg.data) != NUM_JOINTS:
            self.count(
                CommandRejected("wrong_shape", f"pwm_command needs {NUM_JOINTS} duties, got {len(msg.data)}"),
                "wrong_shape",
            )
            return
        try:
            self.sink.set_pwm(np.asarray(msg.data, dtype=np.float64))
        except CommandRejected as err:
            self.reject(err, err.reason)
