"""Training data from recorded episodes: frames paired with labels, cached, split by episode (pure).

Pairing: every camera frame is paired with the joint positions linearly interpolated at the
frame's header stamp (joint_states come at ~200 Hz, so the two nearest samples are <= 5 ms
apart).  Frames stamped before the first or after the last joint state of the episode are
dropped (no extrapolation), and so are frames whose position or label would be interpolated
across a joint_states gap longer than ``MAX_JOINT_GAP_S`` (a yanked serial port, a stalled
driver: the hand's state is unknown there).  Labels follow a ``labels.LabelRule``.

Cache: decoding bags is the slow part, so ``build_dataset`` writes, once per fingerprint,
``<cache_dir>/<fingerprint>/`` with ``frames.npy`` ``(N, 160, 320, 3)`` uint8 (the camera
images at model size, opened as a read-only memmap), ``labels.npy`` ``(N, 15)`` uint8,
``positions.npy`` ``(N, 15)`` float32 radians, ``episode.npy`` ``(N,)`` int32 and
``index.json`` (episodes, rule, label statistics).  The YUV/blur/standardisation is applied per
batch by ``preprocessing`` and not cached, because the brightness augmentation must act on RGB
before it (as in the authors' code); it costs ~1 ms a frame, small next to a training step.
The fingerprint hashes every bag file's bytes, the label rule and the cache format, so a
changed bag or rule builds a new cache and an unchanged one is reused.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hiro_bc import episode_quality, episode_reader, preprocessing
from hiro_bc.errors import DatasetError, EpisodeError
from hiro_bc.labels import LabelRule, interpolate_positions, step_labels
from hiro_msgs_py.joints import JOINT_NAMES, NUM_JOINTS

CACHE_FORMAT = 4
"""Part of the fingerprint: 2 = frames in a joint_states gap dropped; 3 = labels may be int8
-1/0/+1 (ternary) and episodes carry their ``quality``; 4 = joint states beyond the joint
limits dropped (``episode_reader.usable_rows``)."""

MAX_JOINT_GAP_S = 0.1
"""Longest interval between two joint states a frame's position or label may be interpolated
across (20 periods of the 200 Hz stream)."""


@dataclass(frozen=True)
class FrameDataset:
    """Frames and labels of a set of episodes (arrays may be read-only memmaps)."""

    frames: np.ndarray  # (N, 160, 320, 3) uint8 RGB
    labels: np.ndarray  # (N, 15) uint8
    positions: np.ndarray  # (N, 15) float32 radians at the frame time
    episode: np.ndarray  # (N,) int32 index into ``episodes``
    episodes: tuple[dict[str, Any], ...]  # key, task, success, frames, path
    rule: LabelRule
    fingerprint: str

    def __len__(self) -> int:
        return int(self.labels.shape[0])

    def indices_of(self, keys: set[str]) -> np.ndarray:
        """Frame indices of the episodes whose key is in ``keys``."""
        ids = [i for i, e in enumerate(self.episodes) if e["key"] in keys]
        return np.flatnonzero(np.isin(self.episode, ids))


def fingerprint(paths: list[Path], rule: LabelRule) -> str:
    """sha256 (first 16 hex digits) over the bags' files, the label rule and the cache format."""
    h = hashlib.sha256()
    h.update(
        json.dumps(
            {"format": CACHE_FORMAT, "rule": rule.to_dict(), "preprocessing": preprocessing.PREPROCESSING},
            sort_keys=True,
        ).encode()
    )
    for path in paths:
        h.update(f"{path.parent.name}/{path.name}\0".encode())
        for f in sorted(p for p in path.iterdir() if p.is_file()):
            h.update(f"{f.name}\0{f.stat().st_size}\0".encode())
            with open(f, "rb") as fh:
                while chunk := fh.read(1 << 20):
                    h.update(chunk)
    return h.hexdigest()[:16]


def select_episodes(
    roots: list[Path], *, tasks: tuple[str, ...] = (), success: tuple[str, ...] = ("true",)
) -> list[episode_reader.EpisodeInfo]:
    """Episodes under ``roots`` whose task is in ``tasks`` (all if empty) and success in ``success``."""
    infos = [episode_reader.read_episode_info(p) for p in episode_reader.find_episodes(roots)]
    chosen = [i for i in infos if (not tasks or i.task in tasks) and i.success in success]
    if not chosen:
        seen = sorted({(i.task, i.success) for i in infos})
        raise DatasetError(
            f"no episode under {[str(r) for r in roots]} with task in {tasks or 'any'} "
            f"and success in {success}; found (task, success): {seen}"
        )
    return chosen


@dataclass(frozen=True)
class AlignedFrames:
    """Which camera frames of an episode are kept, in what order, and their joint values.

    ``order``: ``(K,)`` indices into the episode's frames in bag order (kept frames, by stamp).
    ``stamp_ns``: ``(K,)`` int64 their stamps.  ``positions``: ``(K, 15)`` float64 radians at
    those stamps.  ``labels``: ``(K, 15)`` uint8 step labels of the rule.
    """

    order: np.ndarray
    stamp_ns: np.ndarray
    positions: np.ndarray
    labels: np.ndarray


def align_frames(frame_ns: np.ndarray, joint_ns: np.ndarray, joint_q: np.ndarray, rule: LabelRule) -> AlignedFrames:
    """Pair camera frames (stamps ``(F,)`` ns, bag order) with the joint stream (the one rule
    of the training set and the LeRobot export): frames outside the joint-state time range are
    dropped, the rest sorted by stamp, positions interpolated and labels derived at their stamps.
    """
    frame_ns = np.asarray(frame_ns, dtype=np.int64)
    horizon_ns = int(round(rule.horizon_s * 1e9))
    usable = (frame_ns >= joint_ns[0]) & (frame_ns <= joint_ns[-1])
    usable &= ~in_joint_gap(frame_ns, joint_ns) & ~in_joint_gap(frame_ns + horizon_ns, joint_ns)
    inside = np.flatnonzero(usable)
    order = inside[np.argsort(frame_ns[inside], kind="stable")]
    fns = frame_ns[order]
    return AlignedFrames(
        order, fns, interpolate_positions(joint_ns, joint_q, fns), step_labels(fns, joint_ns, joint_q, rule)
    )


def in_joint_gap(t_ns: np.ndarray, joint_ns: np.ndarray, max_gap_s: float = MAX_JOINT_GAP_S) -> np.ndarray:
    """``(K,)`` bool: ``t_ns`` falls between two joint states more than ``max_gap_s`` apart."""
    k = np.searchsorted(joint_ns, t_ns, side="right")
    inner = (k > 0) & (k < len(joint_ns))
    kk = np.clip(k, 1, max(len(joint_ns) - 1, 1))
    wide = (joint_ns[kk] - joint_ns[kk - 1]) > int(max_gap_s * 1e9) if len(joint_ns) > 1 else np.zeros(len(k), bool)
    return np.asarray(inner & wide, dtype=bool)


def _pair_episode(
    info: episode_reader.EpisodeInfo, rule: LabelRule
) -> tuple[list[np.ndarray | None], np.ndarray, np.ndarray, episode_quality.Quality]:
    """One episode's model-size frames (in frame order), their labels ``(n, 15)``, positions
    and stream quality (EpisodeError when it breaks a bound)."""
    episode_reader.check_task(info)
    quality = episode_quality.check(*episode_reader.stream_times(info.path))
    if quality.problems:
        raise EpisodeError(f"{info.path}: refused: {'; '.join(quality.problems)}")
    joint_ns, joint_q = episode_reader.read_joint_states(info.path)
    frame_ns = []
    frames = []
    for ns, rgb in episode_reader.iter_images(info.path):
        frame_ns.append(ns)
        frames.append(preprocessing.to_model_size(rgb) if joint_ns[0] <= ns <= joint_ns[-1] else None)
    aligned = align_frames(np.asarray(frame_ns, dtype=np.int64), joint_ns, joint_q, rule)
    if not len(aligned.order):
        raise EpisodeError(f"{info.path}: no camera frame lies within the joint_states time range")
    return [frames[i] for i in aligned.order], aligned.labels, aligned.positions.astype(np.float32), quality


def build_dataset(
    infos: list[episode_reader.EpisodeInfo], rule: LabelRule, cache_dir: Path, *, progress: bool = False
) -> FrameDataset:
    """Build (or reuse) the cached dataset of ``infos`` under ``cache_dir``."""
    if not infos:
        raise DatasetError("no episodes given")
    infos = sorted(infos, key=lambda i: i.key)
    fp = fingerprint([i.path for i in infos], rule)
    target = Path(cache_dir) / fp
    if not (target / "index.json").is_file():
        _write_cache(infos, rule, target, fp, progress)
    return load_cache(target)


def _write_cache(
    infos: Sequence[episode_reader.EpisodeInfo], rule: LabelRule, target: Path, fp: str, progress: bool
) -> None:
    counts = [episode_reader.count_images(i.path) for i in infos]
    tmp = target.with_name(f".{target.name}.tmp{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    try:
        h, w = preprocessing.INPUT_HEIGHT, preprocessing.INPUT_WIDTH
        frames = np.lib.format.open_memmap(tmp / "frames.npy", mode="w+", dtype=np.uint8, shape=(sum(counts), h, w, 3))
        labels, positions, episode, episodes = [], [], [], []
        n = 0
        iterator = infos
        if progress:
            from tqdm import tqdm

            iterator = tqdm(infos, desc="decoding episodes", unit="ep")
        for e, info in enumerate(iterator):
            ep_frames, ep_labels, ep_pos, quality = _pair_episode(info, rule)
            if len(ep_frames) > counts[e]:  # ``frames`` was sized from the metadata's counts
                raise EpisodeError(
                    f"{info.path}: holds more camera images than its "
                    f"metadata.yaml counts ({counts[e]}); refusing the episode"
                )
            for f in ep_frames:
                frames[n] = f
                n += 1
            labels.append(ep_labels)
            positions.append(ep_pos)
            episode.append(np.full(len(ep_frames), e, dtype=np.int32))
            episodes.append(
                {
                    "key": info.key,
                    "task": info.task,
                    "success": info.success,
                    "frames": len(ep_frames),
                    "path": str(info.path),
                    "quality": quality.to_dict(),
                }
            )
        frames.flush()
        del frames
        if n != sum(counts):  # frames outside the joint-state range were dropped: shrink
            full = np.load(tmp / "frames.npy", mmap_mode="r")
            np.save(tmp / "frames_trim.npy", full[:n])
            del full
            os.replace(tmp / "frames_trim.npy", tmp / "frames.npy")
        all_labels = np.concatenate(labels)
        np.save(tmp / "labels.npy", all_labels)
        np.save(tmp / "positions.npy", np.concatenate(positions))
        np.save(tmp / "episode.npy", np.concatenate(episode))
        index = {
            "format": CACHE_FORMAT,
            "fingerprint": fp,
            "rule": rule.to_dict(),
            "episodes": episodes,
            "label_stats": label_stats(all_labels),
        }
        (tmp / "index.json").write_text(json.dumps(index, indent=1))
        try:
            os.replace(tmp, target)
        except OSError:  # another process finished the same cache first: keep theirs
            if not (target / "index.json").is_file():
                raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def load_cache(target: Path) -> FrameDataset:
    """Open a cache directory written by ``build_dataset`` (frames as a read-only memmap)."""
    try:
        index = json.loads((target / "index.json").read_text())
        if index.get("format") != CACHE_FORMAT:
            raise DatasetError(f"{target}: cache format {index.get('format')} != {CACHE_FORMAT}")
        return FrameDataset(
            frames=np.load(target / "frames.npy", mmap_mode="r"),
            labels=np.load(target / "labels.npy"),
            positions=np.load(target / "positions.npy"),
            episode=np.load(target / "episode.npy"),
            episodes=tuple(index["episodes"]),
            rule=LabelRule.from_dict(index["rule"]),
            fingerprint=index["fingerprint"],
        )
    except (OSError, ValueError, KeyError) as err:
        raise DatasetError(f"{target}: broken dataset cache ({err}); delete it to rebuild") from err


def split_by_episode(dataset: FrameDataset, val_fraction: float, seed: int) -> tuple[list[str], list[str]]:
    """Episode keys ``(train, val)``: a seeded shuffle of the episodes, never splitting one.

    ``val_fraction`` 0 gives no validation; otherwise at least one episode goes to each side.
    """
    if not 0.0 <= val_fraction < 1.0:
        raise DatasetError(f"val_fraction must be in [0, 1), got {val_fraction}")
    keys = sorted(e["key"] for e in dataset.episodes)
    if val_fraction == 0.0:
        return keys, []
    if len(keys) < 2:
        raise DatasetError(
            f"a validation split needs >= 2 episodes, got {len(keys)} ({keys}); record more or pass val_fraction 0"
        )
    rng = np.random.default_rng(seed)
    order = [keys[i] for i in rng.permutation(len(keys))]
    n_val = min(max(1, round(val_fraction * len(keys))), len(keys) - 1)
    return sorted(order[n_val:]), sorted(order[:n_val])


def require_positive_labels(dataset: FrameDataset, idx: np.ndarray) -> None:
    """DatasetError unless every task among frames ``idx`` has at least one step (a nonzero
    label): a task whose demonstrations never step would train a model that never moves."""
    tasks = np.array([dataset.episodes[e]["task"] for e in dataset.episode[idx]]) if len(idx) else np.array([])
    for task in sorted(set(tasks.tolist())):
        mine = idx[tasks == task]
        if not np.any(dataset.labels[mine] != 0):
            n_eps = len({int(e) for e in dataset.episode[mine]})
            raise DatasetError(
                f"task {task!r}: no positive label in {len(mine)} training frames of {n_eps} episode(s) "
                f"(label rule {dataset.rule.to_dict()}): the demonstrations never move a joint "
                f"by a step; refusing to train on them"
            )


def label_stats(labels: np.ndarray) -> dict[str, dict[str, float]]:
    """Per joint: number of frames, positives (steps either way), lowering steps and the
    positive rate."""
    n = int(labels.shape[0])
    pos = (labels != 0).sum(axis=0) if n else np.zeros(NUM_JOINTS)
    neg = (labels.astype(np.int8) < 0).sum(axis=0) if n else np.zeros(NUM_JOINTS)
    return {
        name: {"frames": n, "positives": int(pos[j]), "down": int(neg[j]), "rate": float(pos[j] / n) if n else 0.0}
        for j, name in enumerate(JOINT_NAMES)
    }


def format_label_stats(stats: dict[str, dict[str, float]]) -> str:
    """A small text table of ``label_stats``."""
    lines = [f"{'joint':<18}{'positives':>10}{'rate':>8}"]
    for name, s in stats.items():
        lines.append(f"{name:<18}{int(s['positives']):>10}{s['rate']:>8.3f}")
    return "\n".join(lines)
