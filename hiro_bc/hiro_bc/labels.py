"""From a recorded joint trajectory to per-frame step labels (pure numpy): the paper's binary
steps, or ternary steps (beyond the paper) that also lower a joint.

The paper records, per camera frame, fifteen binary values: 1 when that joint "should rotate by
1 degree" now, 0 when no response is needed.  At test time every 1 raises that joint's target
by ``JOINT_STEP_RAD`` (1 degree).  Two documented rules derive those labels from the recorded
positions ``q`` (radians) sampled at the frame times ``t_k``:

``tracking`` (default)
    A reference ``c`` starts at ``q(t_0)`` and plays the policy's integrator: at frame ``k`` the
    goal is ``g = q(t_k + horizon)``.  If ``g - c >= step`` the label is 1 and ``c += step``;
    otherwise the label is 0 and ``c = min(c, g)`` (steps only raise a joint, so when the
    demonstration opens a joint the reference follows it down and re-closing steps again).
    Replaying the labels through ``+1 degree per 1`` reproduces the rising parts of the
    demonstration to within one step wherever it moves at most one step per frame; slow
    motions (below one step per frame) still produce steps, every few frames.
``lookahead``
    Label 1 when ``q(t_k + horizon) - q(t_k) >= step``: the recorded position will be at least
    one step higher ``horizon`` seconds from now.  Simple, but a joint moving slower than one
    step per ``horizon`` never gets a 1.

The action mode (``LabelRule.action``):

``binary`` (default, the paper's)
    Labels 0/1, steps only raise a joint, as above.
``ternary``
    Labels -1/0/+1 (``tracking`` only): the reference follows the demonstration both ways:
    ``g - c >= step`` gives +1 and ``c += step``; ``c - g >= step`` gives -1 and ``c -= step``;
    otherwise 0.  Replaying the labels through ``+-1 degree`` reproduces the whole
    demonstration (flex and return) to within one step wherever it moves at most one step
    per frame.

``q(t_k + horizon)`` is linearly interpolated in the joint-state stream and held at its last
value past the end.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Literal

import numpy as np

from hiro_msgs_py.joints import JOINT_STEP_RAD, NUM_JOINTS
from hiro_msgs_py.tasks import CAMERA_RATE_HZ

LabelKind = Literal["tracking", "lookahead"]
ActionMode = Literal["binary", "ternary"]
ACTION_MODES: tuple[ActionMode, ...] = ("binary", "ternary")


@dataclass(frozen=True)
class LabelRule:
    """How labels are derived; stored in checkpoints and part of the dataset fingerprint."""

    kind: LabelKind = "tracking"
    horizon_s: float = 1.0 / CAMERA_RATE_HZ
    step_rad: float = JOINT_STEP_RAD
    action: ActionMode = "binary"

    def __post_init__(self) -> None:
        if self.action not in ACTION_MODES:
            raise ValueError(f"label action must be one of {ACTION_MODES}, got {self.action!r}")
        if self.action == "ternary" and self.kind != "tracking":
            raise ValueError("ternary labels follow the 'tracking' rule only")
        if self.kind not in ("tracking", "lookahead"):
            raise ValueError(f"label rule kind must be 'tracking' or 'lookahead', got {self.kind!r}")
        if not (0.0 <= self.horizon_s <= 5.0):
            raise ValueError(f"label horizon_s must be in [0, 5] s, got {self.horizon_s}")
        if not (0.0 < self.step_rad < 0.5):
            raise ValueError(f"label step_rad must be in (0, 0.5) rad, got {self.step_rad}")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> LabelRule:
        # checkpoints and caches from before the action mode are binary
        return cls(
            kind=data["kind"],
            horizon_s=float(data["horizon_s"]),
            step_rad=float(data["step_rad"]),
            action=data.get("action", "binary"),
        )


def interpolate_positions(stamps_ns: np.ndarray, positions: np.ndarray, query_ns: np.ndarray) -> np.ndarray:
    """Positions ``(M, 15)`` at ``stamps_ns`` (M,) linearly interpolated at ``query_ns`` (K,).

    Held constant outside the recorded range.  Returns ``(K, 15)`` float64 radians.
    """
    t = (stamps_ns - stamps_ns[0]).astype(np.float64)
    q = (query_ns - stamps_ns[0]).astype(np.float64)
    out = np.empty((query_ns.shape[0], positions.shape[1]), dtype=np.float64)
    for j in range(positions.shape[1]):
        out[:, j] = np.interp(q, t, positions[:, j])
    return out


def step_labels(
    frame_ns: np.ndarray, joint_ns: np.ndarray, joint_positions: np.ndarray, rule: LabelRule = LabelRule()
) -> np.ndarray:
    """Per-frame labels ``(K, 15)`` for frames at ``frame_ns`` (K,), increasing: uint8 0/1
    (binary) or int8 -1/0/+1 (ternary).

    ``joint_ns`` (M,) increasing, ``joint_positions`` (M, 15) radians, canonical order.
    """
    if joint_positions.ndim != 2 or joint_positions.shape[1] != NUM_JOINTS:
        raise ValueError(f"joint positions must be (M, {NUM_JOINTS}), got {joint_positions.shape}")
    dtype = np.int8 if rule.action == "ternary" else np.uint8
    if len(frame_ns) == 0:
        return np.zeros((0, NUM_JOINTS), dtype=dtype)
    horizon_ns = np.int64(round(rule.horizon_s * 1e9))
    goal = interpolate_positions(joint_ns, joint_positions, frame_ns + horizon_ns)
    if rule.kind == "lookahead":
        now = interpolate_positions(joint_ns, joint_positions, frame_ns)
        # a tiny tolerance so that an exact one-step rise counts despite float rounding
        rises: np.ndarray = (goal - now >= rule.step_rad - 1e-9).astype(np.uint8)
        return rises
    labels = np.zeros(goal.shape, dtype=dtype)
    ref = interpolate_positions(joint_ns, joint_positions, frame_ns[:1])[0]
    if rule.action == "ternary":
        for k in range(goal.shape[0]):
            up = goal[k] - ref >= rule.step_rad - 1e-9
            down = ref - goal[k] >= rule.step_rad - 1e-9
            labels[k] = up.astype(np.int8) - down.astype(np.int8)
            ref = ref + labels[k] * rule.step_rad
        return labels
    for k in range(goal.shape[0]):
        fire = goal[k] - ref >= rule.step_rad - 1e-9
        labels[k] = fire
        ref = np.where(fire, ref + rule.step_rad, np.minimum(ref, goal[k]))
    return labels


def replay(labels: np.ndarray, start: np.ndarray, step_rad: float = JOINT_STEP_RAD) -> np.ndarray:
    """The targets ``(K, 15)`` an integrator reaches from ``start`` (15,) after each frame's
    steps (0/1 or -1/0/+1)."""
    return start[None, :] + np.cumsum(labels.astype(np.float64), axis=0) * step_rad
