"""Real training steps on synthetic demonstrations: the loss falls, resume continues exactly,
the executables write what they promise."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from hiro_bc import checkpoint, evaluate_cli, train_cli
from hiro_bc.dataset import build_dataset, select_episodes, split_by_episode
from hiro_bc.errors import CheckpointError
from hiro_bc.labels import LabelRule
from hiro_bc.model import ModelConfig, build_model
from hiro_bc.training import TrainConfig, evaluate_frames, seed_epoch, train

TINY = dict(steps_per_epoch=5, batch_size=8, threads=1, val_batch_size=32)


@pytest.fixture
def data(recordings: Path, tmp_path: Path):
    return build_dataset(select_episodes([recordings / "session_a"]), LabelRule(), tmp_path / "cache")


@pytest.mark.slow  # ~6-20 s on the shared 2 cores
def test_tiny_training_lowers_the_loss(data, tmp_path: Path) -> None:
    train_keys, val_keys = split_by_episode(data, 0.25, seed=0)
    model_cfg = ModelConfig()
    cfg = TrainConfig(epochs=3, lr=3e-3, **TINY)
    idx = data.indices_of(set(train_keys))
    seed_epoch(cfg.seed, 0)
    before, _, _ = evaluate_frames(build_model(model_cfg), data, idx, model_cfg, "cpu")
    result = train(data, train_keys, val_keys, model_cfg, cfg, tmp_path / "run", progress=False, log=lambda _: None)
    model, ckpt = checkpoint.load_model(result.last_checkpoint)
    after, metrics, _ = evaluate_frames(model, data, idx, model_cfg, "cpu")
    assert after < 0.92 * before, (before, after)  # deterministic: seeded, 1 thread
    assert [r.epoch for r in result.history] == [1, 2, 3]
    assert all(r.val_loss is not None and len(r.val_f1) == 15 for r in result.history)
    assert ckpt.meta["dataset_fingerprint"] == data.fingerprint
    assert ckpt.meta["val_episodes"] == val_keys and ckpt.meta["train_episodes"] == train_keys
    assert ckpt.meta["label_rule"] == LabelRule().to_dict()
    assert (tmp_path / "run" / "loss.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert metrics["accuracy"].shape == (15,)


def test_resume_continues_exactly(data, tmp_path: Path) -> None:
    train_keys, val_keys = split_by_episode(data, 0.0, seed=0)
    model_cfg = ModelConfig(arch="paper")
    quiet = dict(progress=False, log=lambda _: None)
    TINY = dict(steps_per_epoch=3, batch_size=4, threads=1)  # noqa: N806 - exactness needs no size
    full = train(data, train_keys, val_keys, model_cfg, TrainConfig(epochs=2, **TINY), tmp_path / "full", **quiet)
    train(data, train_keys, val_keys, model_cfg, TrainConfig(epochs=1, **TINY), tmp_path / "part", **quiet)
    resumed = train(
        data,
        train_keys,
        val_keys,
        model_cfg,
        TrainConfig(epochs=2, **TINY),
        tmp_path / "part",
        resume=tmp_path / "part" / "last.pt",
        **quiet,
    )
    a = checkpoint.load_checkpoint(full.last_checkpoint).model_state
    b = checkpoint.load_checkpoint(resumed.last_checkpoint).model_state
    for k in a:
        torch.testing.assert_close(a[k], b[k], rtol=1e-5, atol=1e-6)
    assert [r.epoch for r in resumed.history] == [1, 2]
    assert resumed.history[1].train_loss == pytest.approx(full.history[1].train_loss, rel=1e-4)
    with pytest.raises(CheckpointError, match="model config"):
        train(
            data,
            train_keys,
            val_keys,
            ModelConfig(arch="pilotnet"),
            TrainConfig(epochs=3, **TINY),
            tmp_path / "other",
            resume=tmp_path / "part" / "last.pt",
            **quiet,
        )


def test_train_and_evaluate_executables(recordings: Path, tmp_path: Path, capsys) -> None:
    out, cache = tmp_path / "run", tmp_path / "cache"
    rc = train_cli.main(
        [
            "--data",
            str(recordings),
            "--out",
            str(out),
            "--epochs",
            "1",
            "--steps-per-epoch",
            "2",
            "--batch-size",
            "4",
            "--threads",
            "1",
            "--cache-dir",
            str(cache),
            "--no-progress",
            "--arch",
            "paper",
            "--loss",
            "mse",
        ]
    )
    assert rc == 0
    text = capsys.readouterr().out
    assert "5 episodes (4 train, 1 validation)" in text and "epoch 1/1 train_loss" in text
    for name in ("last.pt", "best.pt", "loss.png", "history.csv", "history.json", "label_stats.json"):
        assert (out / name).is_file(), name
    rc = evaluate_cli.main(
        [
            "--checkpoint",
            str(out / "best.pt"),
            "--data",
            str(recordings),
            "--cache-dir",
            str(cache),
            "--json",
            str(tmp_path / "eval.json"),
        ]
    )
    assert rc == 0
    scores = json.loads((tmp_path / "eval.json").read_text())
    meta = checkpoint.load_checkpoint(out / "best.pt").meta
    assert scores["episodes"] == meta["val_episodes"] and scores["frames"] == 24
    assert len(scores["f1"]) == 15 and np.isfinite(scores["loss"])
    # bad input: a clear one-line error and exit code 1
    assert train_cli.main(["--data", str(tmp_path / "none"), "--out", str(out)]) == 1
    assert "no such file" in capsys.readouterr().err


def test_prior_bias_starts_each_joint_at_its_label_rate() -> None:
    import numpy as np
    import torch

    from hiro_bc.model import ModelConfig, build_model
    from hiro_bc.training import PRIOR_RATE_CLIP, set_prior_bias

    labels = np.zeros((200, 15), dtype=np.uint8)
    labels[:80, 5] = 1  # index_pip steps in 40 % of the frames; the other joints never
    labels[:, 7] = 1  # middle_mcp_pitch always
    for loss in ("bce", "mse"):
        model = build_model(ModelConfig(loss=loss)).eval()
        rates = set_prior_bias(model, labels, loss)
        assert rates[5] == 0.4 and rates[0] == PRIOR_RATE_CLIP and rates[7] == 1 - PRIOR_RATE_CLIP
        last = [m for m in model.modules() if isinstance(m, torch.nn.Linear)][-1]
        start = torch.sigmoid(last.bias) if loss == "bce" else last.bias
        assert np.allclose(start.detach().numpy(), rates, atol=1e-6)
