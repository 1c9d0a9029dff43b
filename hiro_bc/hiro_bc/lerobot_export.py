"""Export recorded episodes as one LeRobot dataset (v3.0) folder (pure: no rclpy).

Frames are the camera frames that ``hiro_bc.dataset.align_frames`` keeps (the training set's
own pairing, so both see the same frames, positions and labels); the layout and features are
those of ``lerobot_format``.  Every episode is checked first (topics, camera size, the rate of
its first frames) and nothing is encoded until all agree; each episode is then read once (twice
only when its camera stamps are out of bag order) while its video encodes, and its whole-episode
rate is checked.  The folder is written under a temporary name beside ``out`` and renamed at
the end, so an error or an interrupt leaves nothing behind.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hiro_bc import episode_reader
from hiro_bc import lerobot_format as F
from hiro_bc.dataset import AlignedFrames, align_frames
from hiro_bc.errors import DatasetError
from hiro_bc.labels import LabelRule, interpolate_positions
from hiro_bc.lerobot_video import VideoWriter
from hiro_msgs_py.joints import NUM_JOINTS


class ExportError(DatasetError):
    """The episodes cannot be exported as one LeRobot dataset (mixed cameras, output exists)."""


RATE_FRAMES = 31
"""Camera frames whose mean rate gives an episode's rate, checked before encoding (the whole
episode's mean rate is checked after)."""
RATE_TOLERANCE = 0.1
"""Episodes whose camera rates differ from the dataset's fps by more than this fraction are
"mixed rates" (publishers run late under load: 14.4 Hz is a 15 Hz camera)."""


@dataclass(frozen=True)
class EpisodePlan:
    """One episode, checked before anything is encoded: its joint stream and camera."""

    info: episode_reader.EpisodeInfo
    size: tuple[int, int]  # camera (height, width), pixels
    rate_hz: float  # mean camera rate over the first RATE_FRAMES frames
    camera_messages: int
    joint_ns: np.ndarray  # (M,) int64
    joint_q: np.ndarray  # (M, 15) float64 radians


def plan_episode(info: episode_reader.EpisodeInfo) -> EpisodePlan:
    """Read an episode's joint stream and its first camera stamps (no pixels decoded)."""
    joint_ns, joint_q = episode_reader.read_joint_states(info.path)
    stamps, size, count = episode_reader.camera_frames_info(info.path, limit=RATE_FRAMES)
    if len(stamps) < 2:
        raise ExportError(f"{info.path}: {len(stamps)} camera frame(s); an episode needs at least 2")
    rate = mean_rate_hz(stamps)
    return EpisodePlan(info, size, rate, count, joint_ns, joint_q)


@dataclass(frozen=True)
class EpisodeFrames:
    """One encoded episode: the aligned frames, their actions and image statistics."""

    aligned: AlignedFrames
    action: np.ndarray  # (K, 15) float64 radians, positions at stamp + rule.horizon_s
    images: F.ImageStats

    def __len__(self) -> int:
        return len(self.aligned.order)


def mean_rate_hz(stamps_ns: np.ndarray) -> float:
    """Frames per second over the span of ``stamps_ns`` (at least 2 stamps)."""
    span = float(np.max(stamps_ns) - np.min(stamps_ns))
    return (len(stamps_ns) - 1) * 1e9 / max(span, 1.0)


def common_camera(plans: list[EpisodePlan]) -> tuple[tuple[int, int], int]:
    """The ``((height, width), fps)`` all episodes share; ExportError naming two that differ."""
    first = plans[0]
    fps = round(float(np.median([p.rate_hz for p in plans])))
    if fps < 1:
        raise ExportError(f"{first.info.key}: camera rate {first.rate_hz:.3f} Hz is below 1 Hz")
    for plan in plans:
        if plan.size != first.size:
            raise ExportError(
                f"mixed camera sizes: {first.info.key} is {first.size[1]}x{first.size[0]}, "
                f"{plan.info.key} is {plan.size[1]}x{plan.size[0]} (export them separately)"
            )
        other = max(plans, key=lambda p: abs(p.rate_hz - plan.rate_hz))
        if abs(plan.rate_hz / fps - 1) > RATE_TOLERANCE:
            raise ExportError(
                f"mixed camera rates: {other.info.key} at {other.rate_hz:.2f} Hz, {plan.info.key} "
                f"at {plan.rate_hz:.2f} Hz (one LeRobot dataset has one fps; export them "
                "separately)"
            )
    return first.size, fps


@dataclass(frozen=True)
class ExportResult:
    """What was written: the folder, episode keys in dataset order, frames, fps."""

    path: Path
    episodes: tuple[str, ...]
    frames: int
    fps: int


def export(
    infos: list[episode_reader.EpisodeInfo],
    out: Path,
    *,
    rule: LabelRule | None = None,
    vcodec: str = F.DEFAULT_VIDEO_CODEC,
    progress: bool = False,
) -> ExportResult:
    """Write ``infos`` (sorted by key) as a LeRobot dataset at ``out`` (must not exist);
    ``rule`` defaults to ``LabelRule()``, the training default; ``vcodec`` names a
    ``lerobot_format.VIDEO_CODECS`` entry."""
    out = Path(out)
    rule = rule or LabelRule()
    if vcodec not in F.VIDEO_CODECS:
        raise ExportError(f"video codec must be one of {sorted(F.VIDEO_CODECS)}, got {vcodec!r}")
    codec = F.VIDEO_CODECS[vcodec]
    if out.exists() or out.is_symlink():
        raise ExportError(f"{out}: output folder exists; choose a new one or remove it first")
    if not infos:
        raise ExportError("no episodes to export")
    plans = [plan_episode(i) for i in sorted(infos, key=lambda i: i.key)]
    (height, width), fps = common_camera(plans)
    tmp = out.with_name(f".{out.name}.partial-{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    try:
        tmp.mkdir(parents=True)
        frames = _write(plans, tmp, fps, (height, width), rule, codec, progress)
        os.rename(tmp, out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return ExportResult(out, tuple(p.info.key for p in plans), frames, fps)


def _write(
    plans: list[EpisodePlan],
    root: Path,
    fps: int,
    size: tuple[int, int],
    rule: LabelRule,
    codec: F.VideoCodec,
    progress: bool,
) -> int:
    import pyarrow as pa
    import pyarrow.parquet as pq

    tasks = F.task_indices([p.info.task for p in plans])
    data_path = root / F.DATA_PATH.format(chunk_index=0, file_index=0)
    data_path.parent.mkdir(parents=True)
    columns: dict[str, list[np.ndarray]] = {}
    episode_rows: list[dict[str, Any]] = []
    images = F.ImageStats()
    start = 0
    with pq.ParquetWriter(data_path, _data_schema(pa), compression="snappy") as writer:
        for e, plan in enumerate(plans):
            chunk, file = F.video_file_index(e)
            video = root / F.VIDEO_PATH.format(video_key=F.IMAGE, chunk_index=chunk, file_index=file)
            frames = _export_episode(plan, video, fps, size, rule, codec, progress)
            images.merge(frames.images)
            data = _frame_columns(frames, e, start, fps, tasks[plan.info.task])
            writer.write_table(pa.table({k: _arrow_column(pa, v) for k, v in data.items()}, schema=_data_schema(pa)))
            for k, v in data.items():
                columns.setdefault(k, []).append(v)
            stats = {k: F.vector_stats(v) for k, v in data.items()}
            stats[F.IMAGE] = frames.images.stats()
            episode_rows.append(_episode_row(plan.info, e, start, len(frames), fps, stats))
            start += len(frames)
    all_stats = {k: F.vector_stats(np.concatenate(v)) for k, v in columns.items()}
    all_stats[F.IMAGE] = images.stats()
    _write_meta(
        pa,
        pq,
        root,
        episode_rows,
        tasks,
        all_stats,
        F.info_json(
            fps=fps,
            height=size[0],
            width=size[1],
            episodes=len(plans),
            frames=start,
            tasks=len(tasks),
            rule=rule,
            camera_rate_hz=float(np.median([p.rate_hz for p in plans])),
            codec=codec,
        ),
    )
    return start


def _frame_columns(frames: EpisodeFrames, episode: int, start: int, fps: int, task_index: int) -> dict[str, np.ndarray]:
    k = len(frames)
    frame = np.arange(k, dtype=np.int64)
    return {
        F.STATE: frames.aligned.positions.astype(np.float32),
        F.ACTION: frames.action.astype(np.float32),
        F.JOINT_STEP: frames.aligned.labels.astype(np.float32),
        F.STAMP: frames.aligned.stamp_ns.astype(np.int64),
        "timestamp": (frame / fps).astype(np.float32),
        "frame_index": frame,
        "episode_index": np.full(k, episode, dtype=np.int64),
        "index": start + frame,
        "task_index": np.full(k, task_index, dtype=np.int64),
    }


def _data_schema(pa: Any) -> Any:
    vector = pa.list_(pa.float32(), NUM_JOINTS)
    return pa.schema(
        [
            (F.STATE, vector),
            (F.ACTION, vector),
            (F.JOINT_STEP, vector),
            (F.STAMP, pa.int64()),
            ("timestamp", pa.float32()),
            ("frame_index", pa.int64()),
            ("episode_index", pa.int64()),
            ("index", pa.int64()),
            ("task_index", pa.int64()),
        ]
    )


def _arrow_column(pa: Any, values: np.ndarray) -> Any:
    if values.ndim == 2:
        return pa.FixedSizeListArray.from_arrays(pa.array(values.ravel()), values.shape[1])
    return pa.array(values)


def _episode_row(
    info: episode_reader.EpisodeInfo,
    episode: int,
    start: int,
    k: int,
    fps: int,
    stats: dict[str, dict[str, np.ndarray]],
) -> dict[str, Any]:
    chunk, file = F.video_file_index(episode)
    return {
        "episode_index": episode,
        "tasks": [info.task],
        "length": k,
        "data/chunk_index": 0,
        "data/file_index": 0,
        "dataset_from_index": start,
        "dataset_to_index": start + k,
        f"videos/{F.IMAGE}/chunk_index": chunk,
        f"videos/{F.IMAGE}/file_index": file,
        f"videos/{F.IMAGE}/from_timestamp": 0.0,
        f"videos/{F.IMAGE}/to_timestamp": k / fps,
        "meta/episodes/chunk_index": 0,
        "meta/episodes/file_index": 0,
        "hiro/source": info.key,
        "hiro/success": info.success,
        "hiro/operator": info.operator,
        "hiro/calibration": info.custom_data.get("hiro.calibration", ""),
        "hiro/notes": info.custom_data.get("hiro.notes", ""),
        **F.flat_stats_row(stats),
    }


def _write_meta(
    pa: Any,
    pq: Any,
    root: Path,
    rows: list[dict[str, Any]],
    tasks: dict[str, int],
    stats: dict[str, dict[str, np.ndarray]],
    info: dict[str, Any],
) -> None:
    import json

    (root / "meta/episodes/chunk-000").mkdir(parents=True)
    pq.write_table(pa.Table.from_pylist(rows), root / F.EPISODES_PATH)
    table = pa.table(
        {"task_index": pa.array(list(tasks.values()), pa.int64()), "task": pa.array(list(tasks), pa.string())}
    )
    table = table.replace_schema_metadata({b"pandas": F.tasks_pandas_metadata()})
    pq.write_table(table, root / F.TASKS_PATH)
    (root / "meta/stats.json").write_text(json.dumps(F.to_json_stats(stats), indent=1))
    (root / "meta/info.json").write_text(json.dumps(info, indent=1))


def _export_episode(
    plan: EpisodePlan,
    video: Path,
    fps: int,
    size: tuple[int, int],
    rule: LabelRule,
    codec: F.VideoCodec,
    progress: bool,
) -> EpisodeFrames:
    """Encode an episode's kept frames in one pass over the bag (a second pass only when its
    camera stamps are out of order), aligned by ``align_frames``."""
    video.parent.mkdir(parents=True, exist_ok=True)
    scan = _Scan(plan)
    bar = _progress(plan, progress)
    try:
        images = _encode(video, _in_bag_order(plan, size, scan, bar), fps, size, codec)
        aligned = align_frames(np.asarray(scan.stamps, dtype=np.int64), plan.joint_ns, plan.joint_q, rule)
        if scan.reordered:
            video.unlink()
            images = _encode(video, _in_stamp_order(plan, aligned.order, size), fps, size, codec)
        elif scan.emitted != aligned.order.tolist():
            raise ExportError(f"{plan.info.path}: camera frames changed while reading the bag")
    finally:
        if bar is not None:
            bar.close()
    if len(aligned.order) < 2:
        raise ExportError(
            f"{plan.info.path}: {len(aligned.order)} camera frame(s) within the "
            "joint_states time range; an episode needs at least 2"
        )
    rate = mean_rate_hz(aligned.stamp_ns)
    if abs(rate / fps - 1) > RATE_TOLERANCE:
        raise ExportError(
            f"{plan.info.path}: camera at {rate:.2f} Hz over the episode, the "
            f"dataset's fps is {fps} (mixed camera rates; export it separately)"
        )
    horizon_ns = np.int64(round(rule.horizon_s * 1e9))
    action = interpolate_positions(plan.joint_ns, plan.joint_q, aligned.stamp_ns + horizon_ns)
    return EpisodeFrames(aligned, action, images)


def _encode(
    path: Path, frames: Iterator[np.ndarray], fps: int, size: tuple[int, int], codec: F.VideoCodec
) -> F.ImageStats:
    stats = F.ImageStats()
    with VideoWriter(path, fps, size, codec) as video:
        for rgb in frames:
            video.add(rgb)
            stats.add(rgb)
    return stats


@dataclass
class _Scan:
    """What one pass over an episode's camera saw: every stamp, the frames it passed on."""

    plan: EpisodePlan
    stamps: list[int] = field(default_factory=list)
    emitted: list[int] = field(default_factory=list)
    reordered: bool = False


def _in_bag_order(plan: EpisodePlan, size: tuple[int, int], scan: _Scan, bar: Any) -> Iterator[np.ndarray]:
    """The frames inside the joint-state time range, in bag order, while their stamps do not
    decrease; after a decrease it only records the remaining stamps (``scan.reordered``)."""
    lo, hi = int(plan.joint_ns[0]), int(plan.joint_ns[-1])
    last = lo
    for i, (ns, rgb) in enumerate(episode_reader.iter_images(plan.info.path)):
        scan.stamps.append(ns)
        if bar is not None:
            bar.update(1)
        if scan.reordered or not lo <= ns <= hi:
            continue
        if ns < last:
            scan.reordered = True
            continue
        _check_size(plan, i, rgb, size)
        last = ns
        scan.emitted.append(i)
        yield rgb


def _in_stamp_order(plan: EpisodePlan, order: np.ndarray, size: tuple[int, int]) -> Iterator[np.ndarray]:
    """The frames ``order`` names, in that order (frames that arrive early are held)."""
    rank = {int(i): r for r, i in enumerate(order)}
    held: dict[int, np.ndarray] = {}
    nxt = 0
    for i, (_, rgb) in enumerate(episode_reader.iter_images(plan.info.path)):
        if i in rank:
            _check_size(plan, i, rgb, size)
            held[rank[i]] = rgb
        while nxt in held:
            yield held.pop(nxt)
            nxt += 1
    if nxt != len(rank):
        raise ExportError(f"{plan.info.path}: camera frames changed while reading the bag")


def _check_size(plan: EpisodePlan, index: int, rgb: np.ndarray, size: tuple[int, int]) -> None:
    if rgb.shape[:2] != size:
        raise ExportError(
            f"{plan.info.path}: camera frame {index} is {rgb.shape[1]}x"
            f"{rgb.shape[0]}, the episode started at {size[1]}x{size[0]}"
        )


def _progress(plan: EpisodePlan, enabled: bool) -> Any:
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=plan.camera_messages, desc=plan.info.key, unit="frame", leave=True)
