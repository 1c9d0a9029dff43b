"""``ros2 run hiro_bc paper_table``: the paper's behaviour-cloning table, reproduced in one command.

    paper_table [--out DIR] [--quick] [--tasks cup ...] [--variants binary ternary ...]
                [--samples-per-task 600] [--episodes-per-task 20] [--seed 100000]
                [--device cpu|cuda] [--stages record train evaluate report]
                [--results docs/results/bc.md]

Stages, each cached and resumable (rerun the command to continue where it stopped):

``record``   per task, successful demonstrations through the recorder (``hiro_sim sim`` +
             ``hiro_teach recorder`` + ``hiro_sim wearer``, ``ros_stages``) until they hold
             ``--samples-per-task`` camera frames (the paper's ~600); reused when present.
``train``    one model per task and variant (``paper_protocol.Variant``: binary / ternary,
             PilotNet / the paper table's net, BCE / the authors' MSE) on the paper's schedule
             (45 epochs x 45 steps, batch 75, Adam; ``--quick`` a reduced one).  A run folder
             is keyed by the dataset fingerprint; an interrupted run resumes from ``last.pt``.
``evaluate`` ``hiro_sim closed_loop`` in lockstep (``mode:=lockstep``, a ``hiro_sim sim`` in
             ``time_mode:=lockstep``): each variant's per-task checkpoints, then the
             baselines (never-step, replay of the nearest demonstration, the scripted wearer)
             on the same held-out seeds; reused when the checkpoints, N and seed match.
``report``   ``--results`` (markdown: the table beside the paper's with Wilson 95 % intervals,
             wall time per stage, checkpoint fingerprints, mode, N) and a plot beside it.

Runs on a ROS domain of its own with loopback discovery; every process it starts is stopped.
``hiro_bc`` does not import ``hiro_sim``: the simulator's executables run as processes.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from hiro_bc import paper_protocol as pp
from hiro_bc.ros_stages import StageError, StageRunner, record_demonstrations, run_guarded
from hiro_msgs_py.ros_isolation import isolate
from hiro_msgs_py.tasks import BC_TASKS

STAGES = ("record", "train", "evaluate", "report")
MAX_RECORD_ROUNDS = 4
SIMULATOR_STAMP = "simulator.txt"
"""In ``demos/<task>``: the ``simulator_fingerprint`` that recorded its last round."""
PAPER_N = 20
"""Held-out evaluation episodes per task by default (the issue's N >= 20)."""
QUICK_N = 3
"""... with ``--quick`` unless ``--episodes-per-task`` is given."""


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="paper_table", description=__doc__.split("\n")[0])
    p.add_argument("--out", type=Path, default=Path("output/paper_table"), help="work folder (kept: the cache)")
    p.add_argument("--quick", action="store_true", help=f"reduced schedule {pp.QUICK_SCHEDULE} and N")
    p.add_argument("--tasks", nargs="+", default=list(BC_TASKS), choices=BC_TASKS)
    p.add_argument("--variants", nargs="+", default=["binary", "ternary"], help="action[-arch[-loss]]")
    p.add_argument("--samples-per-task", type=int, default=pp.PAPER_SAMPLES_PER_TASK)
    p.add_argument(
        "--episodes-per-task",
        type=int,
        default=None,
        help=f"held-out evaluation episodes N (default {PAPER_N}; {QUICK_N} with --quick)",
    )
    p.add_argument("--seed", type=int, default=pp.EVAL_SEED_BASE, help="first evaluation seed")
    p.add_argument("--demo-episodes", type=int, default=4, help="demonstrations recorded per task and round")
    p.add_argument("--teach-time-mode", default="fast", choices=("realtime", "fast"))
    p.add_argument("--device", choices=("cpu", "cuda"), default="cpu")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--baselines", nargs="*", default=list(pp.BASELINES), choices=pp.BASELINES)
    p.add_argument("--stages", nargs="+", default=list(STAGES), choices=STAGES)
    p.add_argument("--results", type=Path, default=None, help="markdown table (default OUT/bc.md)")
    p.add_argument("--step-timeout", type=float, default=3600.0, help="seconds allowed per process step")
    return p


class PaperTable:
    def __init__(self, args: argparse.Namespace) -> None:
        self.args = args
        self.out: Path = Path(args.out).resolve()
        self.runner = StageRunner(self.out / "logs" / time.strftime("%Y%m%d-%H%M%S"), tag="paper_table")
        self.schedule = pp.QUICK_SCHEDULE if args.quick else pp.PAPER_SCHEDULE
        self.simulator = pp.simulator_fingerprint()
        self.variants = [pp.Variant.parse(v) for v in args.variants]
        self.state_path = self.out / "state.json"
        self.state: dict[str, Any] = json.loads(self.state_path.read_text()) if self.state_path.is_file() else {}
        self.state.setdefault("wall_s", {})

    def save_state(self) -> None:
        self.out.mkdir(parents=True, exist_ok=True)
        self.state_path.write_text(json.dumps(self.state, indent=1))

    def timed(self, stage: str, fn: Any) -> None:
        self.runner.say(f"==== stage {stage}")
        t0 = time.monotonic()
        fn()
        spent = time.monotonic() - t0
        self.state["wall_s"][stage] = self.state["wall_s"].get(stage, 0.0) + spent
        self.save_state()
        self.runner.say(f"stage {stage}: {spent:.0f} s (all runs: {self.state['wall_s'][stage]:.0f} s)")

    # -- record ----------------------------------------------------------------------------
    def task_root(self, task: str) -> Path:
        return self.out / "demos" / task

    def successful_frames(self, task: str) -> list[tuple[str, int]]:
        from hiro_bc import episode_reader
        from hiro_bc.errors import BcError

        root = self.task_root(task)
        if not root.is_dir():
            return []
        out = []
        for path in episode_reader.find_episodes([root]):
            try:
                info = episode_reader.read_episode_info(path)
                if info.task == task and info.success == "true" and self.fit_to_train(path):
                    out.append((str(path), episode_reader.count_images(path)))
            except BcError as err:
                self.runner.say(f"skipping {path}: {err}")
        return sorted(out)

    def fit_to_train(self, path: Path) -> bool:
        """``episode_quality``'s verdict on an episode (kept in the state); a refused episode
        is reported once with its reasons and left out."""
        from hiro_bc import episode_quality, episode_reader

        verdicts = self.state.setdefault("quality", {})
        if str(path) not in verdicts:
            quality = episode_quality.check(*episode_reader.stream_times(path))
            verdicts[str(path)] = quality.to_dict()
            if quality.problems:
                self.runner.say(f"refusing {path}: {'; '.join(quality.problems)}")
            self.save_state()
        return not verdicts[str(path)]["problems"]

    def record(self) -> None:
        a = self.args
        for task in a.tasks:
            stamp = self.task_root(task) / SIMULATOR_STAMP
            if stamp.is_file() and stamp.read_text() != self.simulator:
                self.runner.say(
                    f"WARNING {task}: its demonstrations were recorded by another simulator ({stamp.read_text()}, "
                    f"this one {self.simulator}); delete {self.task_root(task)} to record them again"
                )
            for rnd in range(MAX_RECORD_ROUNDS):
                have = sum(n for _, n in self.successful_frames(task))
                if have >= a.samples_per_task:
                    break
                session = self.task_root(task) / f"round_{rnd:02d}"
                if session.exists():
                    continue  # an earlier round (perhaps interrupted): keep what it holds
                self.runner.say(f"{task}: {have} of {a.samples_per_task} frames; recording round {rnd}")
                record_demonstrations(
                    self.runner,
                    session,
                    [task],
                    a.demo_episodes,
                    pp.DEMO_SEED_BASE + 100 * rnd,
                    time_mode=a.teach_time_mode,
                    timeout=a.step_timeout,
                )
                stamp.write_text(self.simulator)
            frames = self.successful_frames(task)
            total = sum(n for _, n in frames)
            self.runner.say(f"{task}: {len(frames)} successful demonstrations, {total} frames")
            if not frames:
                raise StageError(f"{task}: no successful demonstration recorded; see {self.out / 'logs'}")

    # -- train -----------------------------------------------------------------------------
    def logger(self, prefix: str) -> Callable[[str], None]:
        def log(text: str) -> None:
            self.runner.say(f"{prefix}: {text}")

        return log

    def train(self) -> None:
        from hiro_bc.dataset import build_dataset, format_label_stats, label_stats, select_episodes, split_by_episode
        from hiro_bc.training import TrainConfig, train

        a = self.args
        models = self.state.setdefault("models", {})
        for task in a.tasks:
            keys = pp.pick_episodes(self.successful_frames(task), a.samples_per_task)
            if not keys:
                raise StageError(f"{task}: no demonstrations; run the record stage")
            infos = [i for i in select_episodes([self.task_root(task)], tasks=(task,)) if str(i.path) in keys]
            for variant in self.variants:
                data = build_dataset(infos, variant.label_rule(), self.out / "cache")
                run = (
                    self.out
                    / "models"
                    / task
                    / variant.name
                    / f"{data.fingerprint}-{self.schedule.epochs}x{self.schedule.steps_per_epoch}"
                )
                done = run / "done.json"
                if done.is_file():
                    self.runner.say(f"{task} {variant.name}: cached {run}")
                else:
                    train_keys, val_keys = split_by_episode(data, 0.2 if len(data.episodes) >= 3 else 0.0, 0)
                    cfg = TrainConfig(
                        epochs=self.schedule.epochs,
                        steps_per_epoch=self.schedule.steps_per_epoch,
                        batch_size=self.schedule.batch_size,
                        device=a.device,
                        threads=a.threads,
                    )
                    last = run / "last.pt"
                    self.runner.say(f"{task} {variant.name}: {len(data)} frames of {len(data.episodes)} episodes")
                    for line in format_label_stats(label_stats(data.labels)).splitlines():
                        self.runner.say(f"  {line}")
                    t0 = time.monotonic()
                    result = train(
                        data,
                        train_keys,
                        val_keys,
                        variant.model_config(),
                        cfg,
                        run,
                        resume=last if last.is_file() else None,
                        progress=False,
                        log=self.logger(f"{task} {variant.name}"),
                    )
                    done.write_text(json.dumps({"best": str(result.best_checkpoint), "train_s": time.monotonic() - t0}))
                info = json.loads(done.read_text())
                models.setdefault(variant.name, {})[task] = {
                    "checkpoint": info["best"],
                    "dataset_fingerprint": data.fingerprint,
                    "frames": len(data),
                    "episodes": len(data.episodes),
                    "schedule": pp.plain(self.schedule),
                    "train_s": float(info.get("train_s", float("nan"))),
                }
        self.save_state()

    # -- evaluate --------------------------------------------------------------------------
    def closed_loop(self, label: str, params: list[str]) -> Path:
        a = self.args
        out = self.out / "eval" / label
        key = json.dumps(
            {"params": params, "n": a.episodes_per_task, "seed": a.seed, "tasks": a.tasks, "simulator": self.simulator}
        )
        stamp = out / "key.json"
        if (out / "success.csv").is_file() and stamp.is_file() and stamp.read_text() == key:
            self.runner.say(f"evaluation {label}: cached {out}")
            return out
        sim = self.runner.start("hiro_sim", "sim", ["--ros-args", "-p", "time_mode:=lockstep"], ready=r"sim ready")
        try:
            self.runner.run(
                "hiro_sim",
                "closed_loop",
                [
                    "--ros-args",
                    "-p",
                    "mode:=lockstep",
                    "-p",
                    f"tasks:=[{','.join(a.tasks)}]",
                    "-p",
                    f"episodes_per_task:={a.episodes_per_task}",
                    "-p",
                    f"seed:={a.seed}",
                    "-p",
                    f"output_dir:={out}",
                    *params,
                ],
                timeout=a.step_timeout,
                watch=[sim],
            )
        finally:
            self.runner.stop(sim)
        stamp.write_text(key)
        return out

    def evaluate(self) -> None:
        from hiro_bc.checkpoint import load_checkpoint, require_action_mode

        a = self.args
        models = self.state.get("models", {})
        evals = self.state.setdefault("evaluations", {})
        self.state["simulator"] = self.simulator
        for variant in self.variants:
            ckpts = models.get(variant.name, {})
            missing = [t for t in a.tasks if t not in ckpts]
            if missing:
                raise StageError(f"{variant.name}: no model for {missing}; run the train stage")
            for t in a.tasks:  # the column's mode is fixed: a checkpoint of the other is refused
                path = Path(ckpts[t]["checkpoint"])
                require_action_mode(load_checkpoint(path), variant.action, path)
            pairs = ",".join(f"'{t}={ckpts[t]['checkpoint']}'" for t in a.tasks)
            out = self.closed_loop(variant.name, ["-p", f"task_checkpoints:=[{pairs}]", "-p", "baseline:=false"])
            evals[variant.name] = str(out / "success.csv")
        if a.baselines:
            demos = self.out / "demos"
            out = self.closed_loop(
                "baselines",
                [
                    "-p",
                    "baseline:=true",
                    "-p",
                    f"baselines:=[{','.join(a.baselines)}]",
                    "-p",
                    f"demonstrations:={demos}",
                ],
            )
            evals["baselines"] = str(out / "success.csv")
        self.save_state()

    # -- report ----------------------------------------------------------------------------
    def report(self) -> None:
        from hiro_bc.paper_report import write_report

        results: Path = self.args.results or self.out / "bc.md"
        write_report(self.state, self.args, self.schedule, [v.name for v in self.variants], results)
        self.runner.say(f"wrote {results} and {results.with_suffix('.png')}")

    def main(self) -> None:
        self.out.mkdir(parents=True, exist_ok=True)
        for stage in STAGES:
            if stage in self.args.stages:
                self.timed(stage, getattr(self, stage))


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """The command line, with N resolved (``--episodes-per-task`` given wins over ``--quick``)."""
    args = parser().parse_args(argv)
    if args.episodes_per_task is None:
        args.episodes_per_task = QUICK_N if args.quick else PAPER_N
    return args


def main(argv: Sequence[str] | None = None) -> int:
    isolate("HIRO_PAPER_TABLE_DOMAIN_ID")  # loopback discovery, a domain of its own, for the children
    args = parse_args(argv)
    try:
        table = PaperTable(args)
    except ValueError as err:  # a bad --variants entry
        print(f"paper_table: {err}", file=sys.stderr)
        return 1
    return run_guarded("paper_table", table.runner, table.main, "rerun the same command to resume")


if __name__ == "__main__":
    sys.exit(main())
