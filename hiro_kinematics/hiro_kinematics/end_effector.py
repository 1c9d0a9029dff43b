"""The paper's end-effector vector s (Eq. 5), as printed and as the D-H table implies (pure).

Eq. 5 (millimetres), with mu1 = 18, mu2 = 13:

    s = [sigma3 + mu1 cos(t3) sigma1 - mu1 sin(t3) sigma2 + mu2,
         0,
         sigma4 - mu1 cos(t3) sigma2 - mu1 sin(t3) sigma1,
         0, exp(t4 / pi), 0]
    sigma1 = cos t1 cos t2 - sin t1 sin t2 = cos(t1 + t2)
    sigma2 = cos t1 sin t2 + sin t1 cos t2 = sin(t1 + t2)
    sigma3 = 18 cos t1 + 17.5 (cos t1 cos t2 - sin t1 sin t2) = 18 cos t1 + 17.5 cos(t1 + t2)
    sigma4 = -18 sin t1 + 17.5 (cos t1 sin t2 - sin t1 cos t2) = -18 sin t1 + 17.5 sin(t2 - t1)

Where it disagrees with Table 2 and Eqs. 3-4 (the code follows the D-H table everywhere):

1. **No MCP roll.** Eq. 5 is planar (y = 0): its t1, t2, t3 are Table 2's theta2 (MCP pitch),
   theta3 (PIP) and theta4 (DIP), and the 13 mm roll link appears only as the constant mu2.
   It equals the D-H product only at mcp_roll = 0.
2. **x agrees**: 13 + 18 cos t1 + 17.5 cos(t1+t2) + 18 cos(t1+t2+t3), exactly the D-H product.
3. **z disagrees**: sigma4 contains 17.5 sin(t2 - t1) where the D-H product gives
   17.5 sin(t1 + t2).  Apart from that, the printed z has the opposite sign of this package's
   base frame (its flexion goes toward -z0, ours toward +z0: a choice of the pitch axis
   direction, not an error).  ``end_effector_vector_eq5(..., corrected=True)`` fixes sigma4
   and then z_eq5 = -z_dh exactly.
4. **Orientation**: the fifth entry exp(t4 / pi) is not an angle (it is 1, not 0, at the open
   pose).  The D-H product gives the fingertip's flexion t1 + t2 + t3 about the pitch axis
   (and the roll theta1 about z0); :func:`end_effector_vector` returns those in entries 4, 5.
5. **Coupling**: Eq. 5 takes t3 (DIP) as an independent input; on the hand it is lambda(PIP).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from hiro_kinematics.errors import JointInputError
from hiro_kinematics.fk import finger_positions, finger_row_angles
from hiro_kinematics.hand_model import FingerModel

MU1_MM = 18.0
MU2_MM = 13.0


def end_effector_vector_eq5(
    t1: npt.ArrayLike, t2: npt.ArrayLike, t3: npt.ArrayLike, t4: npt.ArrayLike, *, corrected: bool = False
) -> np.ndarray:
    """Eq. 5 as printed: ``(..., 6)`` in millimetres (entries 0-2) and the printed orientation
    entries (3-5).  Arguments in radians, broadcast together.  ``corrected=True`` replaces
    sigma4's sin(t2 - t1) by the D-H product's sin(t1 + t2) (see the module docstring)."""
    t1, t2, t3, t4 = np.broadcast_arrays(*(np.asarray(t, dtype=np.float64) for t in (t1, t2, t3, t4)))
    sigma1 = np.cos(t1) * np.cos(t2) - np.sin(t1) * np.sin(t2)
    sigma2 = np.cos(t1) * np.sin(t2) + np.sin(t1) * np.cos(t2)
    sigma3 = 18.0 * np.cos(t1) + 35.0 * np.cos(t1) * np.cos(t2) / 2 - 35.0 * np.sin(t1) * np.sin(t2) / 2
    if corrected:
        sigma4 = -18.0 * np.sin(t1) - 35.0 * (np.cos(t1) * np.sin(t2) + np.sin(t1) * np.cos(t2)) / 2
    else:
        sigma4 = -18.0 * np.sin(t1) + 35.0 * np.cos(t1) * np.sin(t2) / 2 - 35.0 * np.sin(t1) * np.cos(t2) / 2
    out = np.zeros((*t1.shape, 6))
    out[..., 0] = sigma3 + MU1_MM * np.cos(t3) * sigma1 - MU1_MM * np.sin(t3) * sigma2 + MU2_MM
    out[..., 2] = sigma4 - MU1_MM * np.cos(t3) * sigma2 - MU1_MM * np.sin(t3) * sigma1
    out[..., 4] = np.exp(t4 / np.pi)
    return out


def end_effector_vector(finger: FingerModel, q: npt.ArrayLike) -> np.ndarray:
    """The end-effector vector consistent with the D-H table, in the finger base frame.

    ``q``: ``(3,)`` or ``(N, 3)`` actuated joints (mcp_roll, mcp_pitch, pip), radians; the DIP
    is lambda(pip).  Returns ``(N, 6)`` (or ``(6,)``) laid out like Eq. 5: fingertip x, y, z in
    metres, then 0, the total flexion theta2 + theta3 + theta4 about the pitch axis (where Eq. 5
    prints exp(theta4 / pi)), and the roll theta1 about z0, in radians.  Not validated against
    limits (use fk.check_joints for that).
    """
    arr = np.asarray(q, dtype=np.float64)
    single = arr.ndim == 1
    arr = np.atleast_2d(arr)
    if arr.shape[1:] != (3,) or not np.isfinite(arr).all():
        raise JointInputError(f"need finite (N, 3) finger joints, got shape {np.shape(q)}")
    out = np.zeros((arr.shape[0], 6))
    out[:, :3] = finger_positions(finger, arr, mount=False)
    angles = finger_row_angles(finger, arr)
    offsets = np.array([row.theta_offset for row in finger.dh])
    out[:, 4] = (angles[:, 1:] + offsets[1:]).sum(axis=1)
    out[:, 5] = angles[:, 0] + offsets[0]
    return out[0] if single else out
