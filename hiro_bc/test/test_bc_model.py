"""Model shapes and configuration."""

from __future__ import annotations

import pytest
import torch

from hiro_bc.model import ModelConfig, build_model, loss_function, probabilities


@pytest.mark.parametrize("arch", ["paper", "pilotnet"])
def test_output_shape_and_layers(arch: str) -> None:
    torch.manual_seed(0)
    model = build_model(ModelConfig(arch=arch)).eval()
    with torch.inference_mode():
        out = model(torch.randn(2, 3, 160, 320))
    assert out.shape == (2, 15) and torch.isfinite(out).all()
    convs = [m for m in model.modules() if isinstance(m, torch.nn.Conv2d)]
    dense = [m for m in model.modules() if isinstance(m, torch.nn.Linear)]
    assert [c.out_channels for c in convs] == ([24, 36, 48] if arch == "paper" else [24, 36, 48, 64])
    assert [d.out_features for d in dense] == [50, 10, 15]
    has_bn = any(isinstance(m, torch.nn.BatchNorm2d) for m in model.modules())
    assert has_bn == (arch == "pilotnet")


def test_losses_and_probabilities() -> None:
    logits = torch.tensor([[-20.0, 0.0, 20.0]])
    assert torch.allclose(probabilities(logits, "bce"), torch.tensor([[0.0, 0.5, 1.0]]), atol=1e-6)
    assert torch.equal(probabilities(torch.tensor([[-0.5, 0.3, 1.7]]), "mse"), torch.tensor([[0.0, 0.3, 1.0]]))
    assert isinstance(loss_function("bce"), torch.nn.BCEWithLogitsLoss)
    assert isinstance(loss_function("mse"), torch.nn.MSELoss)


def test_config_validation_and_round_trip() -> None:
    cfg = ModelConfig(arch="paper", loss="mse")
    assert ModelConfig.from_dict(cfg.to_dict()) == cfg
    with pytest.raises(ValueError, match="'resnet'"):
        ModelConfig(arch="resnet")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="'hinge'"):
        ModelConfig(loss="hinge")  # type: ignore[arg-type]


def test_per_joint_metrics() -> None:
    import numpy as np

    from hiro_bc.metrics import format_table, per_joint_metrics

    truth = np.zeros((4, 15), np.uint8)
    pred = np.zeros((4, 15), np.uint8)
    truth[:, 0] = [1, 1, 0, 0]
    pred[:, 0] = [1, 0, 1, 0]  # tp 1, fp 1, fn 1
    pred[:, 1] = [1, 0, 0, 0]  # a false alarm on a joint that never steps
    truth[:, 2] = [1, 0, 0, 0]  # a missed step
    m = per_joint_metrics(pred, truth)
    assert m["accuracy"][0] == 0.5 and m["precision"][0] == 0.5 and m["recall"][0] == 0.5
    assert m["f1"][0] == 0.5
    assert (m["precision"][1], m["recall"][1], m["f1"][1]) == (0.0, 0.0, 0.0)
    assert (m["precision"][2], m["recall"][2], m["f1"][2]) == (0.0, 0.0, 0.0)
    assert (m["precision"][3], m["recall"][3], m["f1"][3], m["accuracy"][3]) == (1, 1, 1, 1)
    assert "mean" in format_table(m)
