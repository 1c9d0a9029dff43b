"""Checkpoints: round trip, refusal of other preprocessing, of unsafe pickles and broken files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from hiro_bc import checkpoint, preprocessing
from hiro_bc.errors import CheckpointError, PreprocessingMismatch
from hiro_bc.labels import LabelRule
from hiro_bc.model import ModelConfig, build_model
from hiro_bc.policy_core import BcPolicy
from hiro_bc.synthetic import synthetic_image


def save(path: Path, cfg: ModelConfig | None = None, **meta_changes) -> torch.nn.Module:
    cfg = cfg or ModelConfig()
    torch.manual_seed(1)
    model = build_model(cfg).eval()
    meta = checkpoint.make_meta(cfg, LabelRule(), "0123456789abcdef", epoch=3)
    meta.update(meta_changes)
    checkpoint.save_checkpoint(path, model, meta, torch.optim.Adam(model.parameters()))
    return model


@pytest.mark.parametrize("arch", ["paper", "pilotnet"])
def test_round_trip_gives_the_same_outputs(tmp_path: Path, arch: str) -> None:
    model = save(tmp_path / "a.pt", ModelConfig(arch=arch))
    loaded, ckpt = checkpoint.load_model(tmp_path / "a.pt")
    x = torch.from_numpy(preprocessing.preprocess_batch(np.stack([synthetic_image(0.3)] * 2)))
    with torch.inference_mode():
        torch.testing.assert_close(loaded(x), model(x))
    assert ckpt.model_config == ModelConfig(arch=arch) and ckpt.meta["epoch"] == 3
    assert ckpt.label_rule == LabelRule() and ckpt.optimizer_state is not None
    assert ckpt.meta["preprocessing"] == preprocessing.PREPROCESSING


def test_other_preprocessing_is_refused(tmp_path: Path) -> None:
    other = {**preprocessing.PREPROCESSING, "color": "cv2.COLOR_RGB2HSV uint8"}
    save(tmp_path / "hsv.pt", preprocessing=other)
    with pytest.raises(PreprocessingMismatch, match="color: checkpoint 'cv2.COLOR_RGB2HSV uint8'"):
        checkpoint.load_model(tmp_path / "hsv.pt")
    with pytest.raises(PreprocessingMismatch):
        BcPolicy(tmp_path / "hsv.pt")


class Payload:
    """Unpickling this runs ``open(marker, "w")``: what an attacker's checkpoint would do."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):  # noqa: ANN204
        return (open, (str(self.marker), "w"))


def test_malicious_pickle_is_refused_without_running(tmp_path: Path) -> None:
    marker = tmp_path / "pwned"
    evil = tmp_path / "evil.pt"
    torch.save(
        {"format": checkpoint.FORMAT, "version": 1, "meta_json": "{}", "model_state": {}, "hook": Payload(marker)}, evil
    )
    with pytest.raises(CheckpointError, match="refused to load"):
        checkpoint.load_checkpoint(evil)
    assert not marker.exists()
    # the same file through an unsafe load really runs the payload: the test above can fail
    torch.load(evil, weights_only=False)
    assert marker.exists()


def test_broken_and_foreign_files_are_refused(tmp_path: Path) -> None:
    with pytest.raises(CheckpointError, match="no such checkpoint"):
        checkpoint.load_checkpoint(tmp_path / "missing.pt")
    (tmp_path / "junk.pt").write_bytes(b"\x00garbage" * 10)
    with pytest.raises(CheckpointError, match="refused to load"):
        checkpoint.load_checkpoint(tmp_path / "junk.pt")
    torch.save({"weights": torch.zeros(3)}, tmp_path / "foreign.pt")
    with pytest.raises(CheckpointError, match="not a hiro_bc checkpoint"):
        checkpoint.load_checkpoint(tmp_path / "foreign.pt")
    model = save(tmp_path / "nan.pt")
    ckpt = torch.load(tmp_path / "nan.pt", weights_only=True)
    ckpt["model_state"]["head.7.bias"][0] = float("nan")
    torch.save(ckpt, tmp_path / "nan.pt")
    with pytest.raises(CheckpointError, match="non-finite"):
        checkpoint.load_checkpoint(tmp_path / "nan.pt")
    del model
    ckpt = torch.load(tmp_path / "nan.pt", weights_only=True)
    ckpt["meta_json"] = '{"model": {}}'
    torch.save(ckpt, tmp_path / "meta.pt")
    with pytest.raises(CheckpointError, match="lacks"):
        checkpoint.load_checkpoint(tmp_path / "meta.pt")


def test_policy_core_thresholds_and_detects_non_finite(tmp_path: Path) -> None:
    model = save(tmp_path / "a.pt")
    policy = BcPolicy(tmp_path / "a.pt", threshold=0.5, threads=1)
    out = policy.infer(synthetic_image(0.5))
    # the policy (channels-last, inference mode) equals the plain network on the same input
    with torch.inference_mode():
        x = torch.from_numpy(preprocessing.preprocess(synthetic_image(0.5))[None])
        want = torch.sigmoid(model(x))[0].numpy()
    np.testing.assert_allclose(out.probabilities, want, atol=1e-5)
    assert out.steps.shape == (15,) and out.steps.dtype == bool
    np.testing.assert_array_equal(out.steps, out.probabilities >= 0.5)
    assert out.latency_ms > 0
    with torch.no_grad():
        policy.model.head[-1].bias.fill_(float("inf"))
    from hiro_bc.errors import PolicyOutputError

    with pytest.raises(PolicyOutputError, match="not finite"):
        policy.infer(synthetic_image(0.5))
    with pytest.raises(ValueError, match="threshold"):
        BcPolicy(tmp_path / "a.pt", threshold=1.5)
