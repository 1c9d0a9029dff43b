"""Bad input of the behaviour-cloning protocol, each refused with its reason: episodes with
dropped camera frames or a camera timing skew, a task without a single step label, and a
checkpoint of the other action mode.  Also: ternary training and old checkpoints loading."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from hiro_bc import checkpoint, episode_quality, synthetic
from hiro_bc.dataset import build_dataset, select_episodes, split_by_episode
from hiro_bc.errors import CheckpointError, DatasetError, EpisodeError
from hiro_bc.labels import LabelRule
from hiro_bc.model import ModelConfig
from hiro_bc.policy_core import BcPolicy
from hiro_bc.training import TrainConfig, evaluate_frames, train

TINY = dict(steps_per_epoch=3, batch_size=8, threads=1, val_batch_size=32)
TERNARY = LabelRule(action="ternary")
QUIET = dict(progress=False, log=lambda _: None)


def one_episode(tmp_path: Path, name: str, **kwargs) -> Path:
    session = tmp_path / name
    session.mkdir()
    synthetic.write_episode(session / "episode_0000", n_frames=40, **kwargs)
    return session


def test_dropped_camera_frames_are_refused_with_the_count(tmp_path: Path) -> None:
    session = one_episode(tmp_path, "dropped", drop_frames=tuple(range(10, 16)))
    with pytest.raises(EpisodeError, match=r"6 of 40 camera frames dropped \(15.0% > 5%\)"):
        build_dataset(select_episodes([session]), LabelRule(), tmp_path / "cache")
    assert not any((tmp_path / "cache").glob("*/index.json"))  # nothing half-built is kept
    # one dropped frame is within the bound: trained on, and the count is kept in the index
    ok = one_episode(tmp_path, "one_dropped", drop_frames=(20,))
    data = build_dataset(select_episodes([ok]), LabelRule(), tmp_path / "cache")
    assert data.episodes[0]["quality"]["dropped"] == 1 and not data.episodes[0]["quality"]["problems"]


def test_a_camera_clock_skewed_beyond_the_bound_is_refused(tmp_path: Path) -> None:
    session = one_episode(tmp_path, "skewed", camera_stamp_offset_ns=400_000_000)
    with pytest.raises(EpisodeError, match=r"camera stamps skewed \+400 ms against joint_states \(bound 250 ms\)"):
        build_dataset(select_episodes([session]), LabelRule(), tmp_path / "cache")
    q = episode_quality.check(
        np.arange(10) * 66_666_667, np.arange(10) * 66_666_667 + 40_000_000, np.arange(50), np.arange(50)
    )
    assert abs(q.skew_s - 0.04) < 1e-9 and not q.problems  # 40 ms: inside the bound


def test_a_task_without_any_step_label_is_refused(tmp_path: Path) -> None:
    session = tmp_path / "still"
    session.mkdir()
    for i in range(2):
        synthetic.write_episode(session / f"episode_{i:04d}", n_frames=24, episode_index=i, close_rate_steps=0.0)
    data = build_dataset(select_episodes([session]), LabelRule(), tmp_path / "cache")
    keys, _ = split_by_episode(data, 0.0, seed=0)
    with pytest.raises(DatasetError, match=r"task 'cup': no positive label in 48 training frames of 2 episode"):
        train(data, keys, [], ModelConfig(), TrainConfig(epochs=1, **TINY), tmp_path / "run", **QUIET)
    assert not (tmp_path / "run" / "last.pt").exists()


@pytest.fixture(scope="module")
def ternary_run(tmp_path_factory: pytest.TempPathFactory):
    root = tmp_path_factory.mktemp("ternary")
    session = root / "strokes"
    session.mkdir()
    for i in range(3):
        synthetic.write_episode(session / f"episode_{i:04d}", n_frames=40, episode_index=i, returns=True)
    data = build_dataset(select_episodes([session]), TERNARY, root / "cache")
    keys, _ = split_by_episode(data, 0.0, seed=0)
    cfg = ModelConfig(arch="paper", action="ternary")
    result = train(data, keys, [], cfg, TrainConfig(epochs=4, lr=3e-3, **TINY), root / "run", **QUIET)
    return data, keys, cfg, result


def test_ternary_labels_train_a_three_way_head(ternary_run) -> None:
    data, keys, cfg, result = ternary_run
    assert data.labels.dtype == np.int8 and (data.labels == -1).any() and (data.labels == 1).any()
    model, ckpt = checkpoint.load_model(result.last_checkpoint, action="ternary")
    assert ckpt.meta["label_rule"]["action"] == "ternary" and ckpt.meta["model"]["action"] == "ternary"
    assert model.head[-1].out_features == 45
    idx = data.indices_of(set(keys))
    loss, metrics, probs = evaluate_frames(model, data, idx, cfg, "cpu")
    assert probs.shape == (len(idx), 15, 3) and np.allclose(probs.sum(axis=2), 1.0, atol=1e-5)
    assert result.history[-1].train_loss < result.history[0].train_loss
    assert np.isfinite(loss) and metrics["accuracy"].shape == (15,)


def test_a_checkpoint_of_the_other_action_mode_is_refused(ternary_run, tmp_path: Path) -> None:
    data, keys, cfg, result = ternary_run
    path = result.last_checkpoint
    with pytest.raises(CheckpointError, match="a ternary-mode checkpoint where binary mode is fixed"):
        BcPolicy(path, action_mode="binary")
    with pytest.raises(CheckpointError, match="ternary-mode checkpoint where binary mode is fixed"):
        checkpoint.require_resumable(path, ModelConfig(arch="paper"), LabelRule())
    policy = BcPolicy(path, action_mode="ternary")
    out = policy.infer(np.zeros((240, 320, 3), np.uint8))
    assert out.steps.dtype == np.int8 and set(np.unique(out.steps)) <= {-1, 0, 1}
    # a ternary head on binary labels is refused before any step
    binary = build_dataset([synthetic_info(data)], LabelRule(), tmp_path / "cache")
    with pytest.raises(DatasetError, match="labels are binary steps, the model's head is ternary"):
        train(binary, keys, [], cfg, TrainConfig(epochs=1, **TINY), tmp_path / "run", **QUIET)


def synthetic_info(data):
    return select_episodes([Path(data.episodes[0]["path"]).parent])[0]


def test_a_checkpoint_from_before_the_action_mode_loads_as_binary(tmp_path: Path) -> None:
    model_cfg = ModelConfig(arch="paper")
    meta = checkpoint.make_meta(model_cfg, LabelRule(), "f" * 16)
    del meta["model"]["action"], meta["label_rule"]["action"]
    net = torch.nn.Module()
    from hiro_bc.model import build_model

    net = build_model(model_cfg)
    checkpoint.save_checkpoint(tmp_path / "old.pt", net, meta)
    stored = json.loads(torch.load(tmp_path / "old.pt", weights_only=True)["meta_json"])
    assert "action" not in stored["model"]
    policy = BcPolicy(tmp_path / "old.pt", action_mode="binary")
    assert checkpoint.action_mode(policy.checkpoint) == "binary"
    out = policy.infer(np.zeros((240, 320, 3), np.uint8))
    assert out.steps.shape == (15,) and set(np.unique(out.steps)) <= {0, 1}
    with pytest.raises(CheckpointError, match="a binary-mode checkpoint where ternary mode is fixed"):
        BcPolicy(tmp_path / "old.pt", action_mode="ternary")
