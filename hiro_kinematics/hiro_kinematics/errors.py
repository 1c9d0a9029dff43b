"""The exceptions of hiro_kinematics (pure; no ROS imports).

Every error is a :class:`KinematicsError` (itself a ``hiro_msgs_py`` ``HiroError``), and the
input errors are also ``ValueError`` so callers that only know the standard library still
catch them.  Messages always show the offending value.
"""

from __future__ import annotations

from hiro_msgs_py.errors import HiroError, JointValueError


class KinematicsError(HiroError):
    """Base class of every hiro_kinematics error."""


class HandModelError(KinematicsError, ValueError):
    """The hand description (``config/hand.yaml``) is missing, malformed or inconsistent."""


class JointInputError(KinematicsError, JointValueError):
    """Joint angles have the wrong shape or are NaN / infinite."""


class JointLimitError(KinematicsError, ValueError):
    """Joint angles lie outside the joint limits of the hand description."""


class CouplingDomainError(KinematicsError, ValueError):
    """A PIP (or DIP) angle lies outside the domain where the coupling law (Eq. 1) is defined."""


class TargetError(KinematicsError, ValueError):
    """An IK target is malformed: unknown or duplicated finger, NaN, wrong shape."""


class UnreachableTargetError(KinematicsError):
    """IK could not bring a fingertip within tolerance of its target.

    ``residuals`` maps finger name -> remaining distance in metres of the failed fingers.
    """

    def __init__(self, message: str, residuals: dict[str, float]) -> None:
        super().__init__(message)
        self.residuals = dict(residuals)
