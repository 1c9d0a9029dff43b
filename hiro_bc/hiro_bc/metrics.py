"""Per-joint classification metrics of binary step predictions (pure numpy)."""

from __future__ import annotations

import numpy as np

from hiro_msgs_py.joints import JOINT_NAMES


def per_joint_metrics(pred: np.ndarray, truth: np.ndarray) -> dict[str, np.ndarray]:
    """``pred``, ``truth`` ``(N, 15)`` 0/1 -> accuracy, precision, recall, F1, each ``(15,)``.

    A joint with neither true nor predicted positives is perfect (precision, recall and F1
    are 1); otherwise an undefined ratio (no predicted, or no true positives) is 0.
    """
    p = pred.astype(bool)
    t = truth.astype(bool)
    tp = (p & t).sum(axis=0).astype(np.float64)
    fp = (p & ~t).sum(axis=0).astype(np.float64)
    fn = (~p & t).sum(axis=0).astype(np.float64)
    n = max(p.shape[0], 1)
    acc = (p == t).sum(axis=0) / n
    empty = (tp + fp + fn) == 0
    precision = np.divide(tp, tp + fp, out=empty.astype(np.float64), where=(tp + fp) > 0)
    recall = np.divide(tp, tp + fn, out=empty.astype(np.float64), where=(tp + fn) > 0)
    f1 = np.divide(2 * tp, 2 * tp + fp + fn, out=np.ones_like(tp), where=~empty)
    return {"accuracy": acc, "precision": precision, "recall": recall, "f1": f1}


def format_table(metrics: dict[str, np.ndarray]) -> str:
    """Joint-by-joint text table of ``per_joint_metrics`` with a mean row."""
    cols = list(metrics)
    lines = [f"{'joint':<18}" + "".join(f"{c:>11}" for c in cols)]
    for j, name in enumerate(JOINT_NAMES):
        lines.append(f"{name:<18}" + "".join(f"{metrics[c][j]:>11.3f}" for c in cols))
    lines.append(f"{'mean':<18}" + "".join(f"{metrics[c].mean():>11.3f}" for c in cols))
    return "\n".join(lines)
