"""Synthetic demonstrations written as real rosbag2 bags in hiro_teach's layout (for tests/bench).

Each episode shows a dark disc on a lit background that grows as the "hand descends"; once the
disc is large (the second half of the episode) a fixed set of joints closes at
``close_rate_steps`` steps per frame.  So the images carry what the labels need, and a small
CNN can learn it.  Bags are written with rosbags' Writer (``Stores.ROS2_JAZZY``), with the
topics ``/camera/image_raw`` (rgb8, 160x320), ``/joint_states`` (15 joints, ``joint_rate_hz``)
and custom_data ``hiro.task``, ``hiro.success``, ``hiro.episode_index``, ``hiro.operator``.
``returns`` makes the joints flex over the third quarter and return over the last (a stroke
only ternary steps imitate); ``drop_frames`` leaves camera frames out and
``camera_stamp_offset_ns`` stamps the camera behind its receive time (the bad-input tests).
``pattern_checkpoint`` writes a checkpoint whose steps are a fixed pattern whatever the image
(the policy node's tests).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from hiro_msgs_py import topics
from hiro_msgs_py.joints import JOINT_NAMES, JOINT_STEP_RAD, NUM_JOINTS
from hiro_msgs_py.tasks import CAMERA_HEIGHT_PX, CAMERA_RATE_HZ, CAMERA_WIDTH_PX

STEP_PATTERN: tuple[bool, ...] = tuple(i % 3 == 0 for i in range(NUM_JOINTS))
"""The steps of ``pattern_checkpoint``'s network: every MCP roll."""

CLOSING_JOINTS: tuple[int, ...] = (1, 2, 4, 5, 7, 8, 10, 11, 13, 14)
"""mcp_pitch and pip of every finger: the joints that close in the synthetic grasp."""


def synthetic_image(progress: float, brightness: float = 1.0) -> np.ndarray:
    """A ``(160, 320, 3)`` uint8 frame: a dark disc whose radius grows with ``progress`` in [0, 1]."""
    h, w = CAMERA_HEIGHT_PX, CAMERA_WIDTH_PX
    yy, xx = np.mgrid[0:h, 0:w]
    radius = 10 + 60 * progress
    inside = (yy - h / 2) ** 2 + (xx - w / 2) ** 2 <= radius**2
    img = np.empty((h, w, 3), dtype=np.float32)
    img[...] = np.array([200.0, 180.0, 150.0]) * brightness
    img[inside] = np.array([40.0, 60.0, 90.0]) * brightness
    img += (xx[..., None] / w) * 30.0  # a gradient so that the blur has something to do
    return np.clip(img, 0, 255).astype(np.uint8)


def synthetic_trajectory(
    t_s: np.ndarray, duration_s: float, close_rate_steps: float = 1.5, returns: bool = False
) -> np.ndarray:
    """Joint positions ``(len(t_s), 15)`` radians: still, then CLOSING_JOINTS rise from mid-way
    (``returns``: rise over the third quarter, fall back over the last)."""
    q = np.zeros((t_s.shape[0], NUM_JOINTS))
    rate = close_rate_steps * JOINT_STEP_RAD * CAMERA_RATE_HZ  # rad/s
    rise = np.clip(t_s - duration_s / 2, 0.0, None) * rate
    if returns:
        peak = 0.75 * duration_s
        rise = np.clip(np.minimum(t_s - duration_s / 2, 2 * peak - duration_s / 2 - t_s), 0.0, None) * rate
    for j in CLOSING_JOINTS:
        q[:, j] = rise
    return q


def write_episode(
    path: Path,
    *,
    n_frames: int = 30,
    task: str = "cup",
    success: str = "true",
    episode_index: int = 0,
    operator: str = "synthetic",
    storage: str = "mcap",
    joint_rate_hz: float = 200.0,
    brightness: float = 1.0,
    start_ns: int = 1_000_000_000_000,
    close_rate_steps: float = 1.5,
    topic_prefix: str = "/",
    returns: bool = False,
    drop_frames: tuple[int, ...] = (),
    camera_stamp_offset_ns: int = 0,
) -> Path:
    """Write one synthetic episode bag at ``path`` (must not exist) and return ``path``.

    ``topic_prefix`` "/" stores fully qualified topic names as the recorder does; "" stores
    the relative names."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_JAZZY)
    Image = ts.types["sensor_msgs/msg/Image"]
    JointState = ts.types["sensor_msgs/msg/JointState"]
    Header = ts.types["std_msgs/msg/Header"]
    Time = ts.types["builtin_interfaces/msg/Time"]

    def header(ns: int, frame_id: str = "") -> Any:  # a rosbags Header
        return Header(stamp=Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000), frame_id=frame_id)

    duration_s = n_frames / CAMERA_RATE_HZ
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    writer = Writer(Path(path), version=9, storage_plugin=plugin)
    writer.open()
    try:
        writer.set_custom_data("hiro.task", task)
        writer.set_custom_data("hiro.success", success)
        writer.set_custom_data("hiro.episode_index", str(episode_index))
        writer.set_custom_data("hiro.operator", operator)
        cam = writer.add_connection(topic_prefix + topics.CAMERA_IMAGE, "sensor_msgs/msg/Image", typestore=ts)
        js = writer.add_connection(topic_prefix + topics.JOINT_STATES, "sensor_msgs/msg/JointState", typestore=ts)
        n_joint = int(duration_s * joint_rate_hz) + 1
        joint_t = np.arange(n_joint) / joint_rate_hz
        frame_t = np.arange(n_frames) / CAMERA_RATE_HZ
        q = synthetic_trajectory(joint_t, duration_s, close_rate_steps, returns)
        events = [(float(t), 0, i) for i, t in enumerate(joint_t)]
        events += [(float(t), 1, i) for i, t in enumerate(frame_t) if i not in drop_frames]
        for t, kind, i in sorted(events):
            ns = start_ns + int(round(t * 1e9))
            if kind == 0:
                msg = JointState(
                    header=header(ns),
                    name=list(JOINT_NAMES),
                    position=q[i].astype(np.float64),
                    velocity=np.zeros(0),
                    effort=np.zeros(0),
                )
                writer.write(js, ns, ts.serialize_cdr(msg, "sensor_msgs/msg/JointState"))
            else:
                img = synthetic_image(i / max(n_frames - 1, 1), brightness)
                msg = Image(
                    header=header(ns - camera_stamp_offset_ns, "hiro_camera_optical"),
                    height=img.shape[0],
                    width=img.shape[1],
                    encoding="rgb8",
                    is_bigendian=0,
                    step=img.shape[1] * 3,
                    data=img.reshape(-1),
                )
                writer.write(cam, ns, ts.serialize_cdr(msg, "sensor_msgs/msg/Image"))
    finally:
        writer.close()
    return Path(path)


def write_session(root: Path, session: str = "session_synthetic", n_episodes: int = 3, **kwargs: object) -> Path:
    """Write ``n_episodes`` episodes under ``root/session/episode_NNNN`` and return the session dir."""
    session_dir = Path(root) / session
    session_dir.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(0)
    for i in range(n_episodes):
        write_episode(
            session_dir / f"episode_{i:04d}",
            episode_index=i,
            brightness=float(rng.uniform(0.8, 1.1)),
            **kwargs,  # type: ignore[arg-type]
        )
    return session_dir


def pattern_checkpoint(path: Path, *, overflow: bool = False, **meta_changes: Any) -> Path:
    """A paper-architecture checkpoint whose steps are ``STEP_PATTERN`` whatever the image
    (bias +-4 after a zeroed last layer: probabilities 0.982 / 0.018), or, with ``overflow``,
    finite weights whose output overflows to inf.  ``meta_changes`` overwrite its metadata."""
    import torch

    from hiro_bc import checkpoint
    from hiro_bc.labels import LabelRule
    from hiro_bc.model import ModelConfig, build_model

    torch.manual_seed(0)
    cfg = ModelConfig(arch="paper")
    model = build_model(cfg)
    with torch.no_grad():
        last, penultimate = model.head[-1], model.head[-3]
        assert isinstance(last, torch.nn.Linear) and isinstance(penultimate, torch.nn.Linear)
        last.weight.zero_()
        last.bias.copy_(torch.tensor([4.0 if p else -4.0 for p in STEP_PATTERN]))
        if overflow:  # relu(0*x + 1) = 1 into weights and bias of 3e38: the sum is inf
            penultimate.weight.zero_()
            penultimate.bias.fill_(1.0)
            last.weight.fill_(3e38)
            last.bias.fill_(3e38)
    meta = checkpoint.make_meta(cfg, LabelRule(), "feedfacefeedface", epoch=1, tasks=["cup"])
    meta.update(meta_changes)
    return checkpoint.save_checkpoint(path, model, meta)
