"""``train`` (``ros2 run hiro_bc train``): recorded episodes -> a behaviour-cloning checkpoint.

    train --data DIR [DIR ...] --out RUN_DIR [--task cup] [--epochs 45] [--steps-per-epoch 45]
          [--batch-size 75] [--lr 1e-3] [--seed 0] [--arch pilotnet|paper] [--loss bce|mse]
          [--device cpu|cuda] [--threads N] [--val-fraction 0.2] [--cache-dir DIR]
          [--label-rule tracking|lookahead] [--horizon-s 0.0667] [--include-unknown]
          [--action binary|ternary]
          [--resume RUN_DIR/last.pt]

Writes RUN_DIR/{last.pt, best.pt, history.json, history.csv, loss.png, label_stats.json}.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from hiro_bc.checkpoint import require_resumable
from hiro_bc.dataset import build_dataset, format_label_stats, label_stats, select_episodes, split_by_episode
from hiro_bc.errors import BcError
from hiro_bc.labels import ACTION_MODES, LabelRule
from hiro_bc.model import ModelConfig
from hiro_bc.training import TrainConfig, train

DEFAULT_CACHE = Path.home() / ".cache" / "hiro_bc"


def parser() -> argparse.ArgumentParser:
    d = TrainConfig()
    p = argparse.ArgumentParser(
        prog="train", description=__doc__.split("\n")[0], formatter_class=argparse.ArgumentDefaultsHelpFormatter
    )
    p.add_argument(
        "--data",
        type=Path,
        nargs="+",
        required=True,
        help="episode, session or recording folders (searched for rosbag2 bags)",
    )
    p.add_argument("--out", type=Path, required=True, help="run folder for checkpoints and plots")
    p.add_argument("--task", action="append", default=[], help="keep only this task (repeatable)")
    p.add_argument(
        "--include-unknown",
        action="store_true",
        help="also train on episodes whose hiro.success is 'unknown' (never 'false')",
    )
    p.add_argument("--epochs", type=int, default=d.epochs)
    p.add_argument("--steps-per-epoch", type=int, default=d.steps_per_epoch)
    p.add_argument("--batch-size", type=int, default=d.batch_size)
    p.add_argument("--lr", type=float, default=d.lr)
    p.add_argument("--seed", type=int, default=d.seed)
    p.add_argument("--val-fraction", type=float, default=d.val_fraction)
    p.add_argument("--augment-probability", type=float, default=d.augment_probability)
    p.add_argument(
        "--no-prior-bias",
        dest="prior_bias",
        action="store_false",
        help="start the output bias at 0 instead of the labels' per-joint log-odds",
    )
    p.add_argument("--arch", choices=("pilotnet", "paper"), default="pilotnet")
    p.add_argument("--loss", choices=("bce", "mse"), default="bce")
    p.add_argument("--device", choices=("cpu", "cuda"), default=d.device)
    p.add_argument("--threads", type=int, default=d.threads, help="torch threads (0: default)")
    p.add_argument("--label-rule", choices=("tracking", "lookahead"), default=LabelRule().kind)
    p.add_argument(
        "--action",
        choices=ACTION_MODES,
        default=LabelRule().action,
        help="binary: the paper's +1/0 steps; ternary: -1/0/+1 steps (labels and head)",
    )
    p.add_argument("--horizon-s", type=float, default=LabelRule().horizon_s)
    p.add_argument("--cache-dir", type=Path, default=DEFAULT_CACHE)
    p.add_argument("--resume", type=Path, help="continue from a last.pt of the same run")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        cfg = TrainConfig(
            epochs=args.epochs,
            steps_per_epoch=args.steps_per_epoch,
            batch_size=args.batch_size,
            lr=args.lr,
            seed=args.seed,
            val_fraction=args.val_fraction,
            augment_probability=args.augment_probability,
            device=args.device,
            threads=args.threads,
            prior_bias=args.prior_bias,
        )
        model_cfg = ModelConfig(arch=args.arch, loss=args.loss, action=args.action)
        rule = LabelRule(kind=args.label_rule, horizon_s=args.horizon_s, action=args.action)
        if args.resume is not None:  # refuse an unusable checkpoint before decoding any bag
            require_resumable(args.resume, model_cfg, rule)
        success = ("true", "unknown") if args.include_unknown else ("true",)
        infos = select_episodes(args.data, tasks=tuple(args.task), success=success)
        dataset = build_dataset(infos, rule, args.cache_dir, progress=not args.no_progress)
        train_keys, val_keys = split_by_episode(dataset, cfg.val_fraction, cfg.seed)
        stats = label_stats(dataset.labels)
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "label_stats.json").write_text(json.dumps(stats, indent=1))
        print(
            f"dataset {dataset.fingerprint}: {len(dataset)} frames from {len(dataset.episodes)} "
            f"episodes ({len(train_keys)} train, {len(val_keys)} validation)"
        )
        print(format_label_stats(stats))
        result = train(
            dataset, train_keys, val_keys, model_cfg, cfg, args.out, resume=args.resume, progress=not args.no_progress
        )
    except (BcError, ValueError, ArithmeticError) as err:
        print(f"train: {err}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("train: interrupted; resume with --resume <out>/last.pt", file=sys.stderr)
        return 130
    print(f"checkpoints: {result.last_checkpoint} {result.best_checkpoint}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
