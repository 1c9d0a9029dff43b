"""`make demo`: the simulated teach -> record -> train -> deploy loop of the HIRO Hand, per task.

Every step runs the project's installed executables as separate ROS processes, exactly as a
user would with `ros2 run` (resolved through the ament index by hiro_msgs_py.launch), through
the stages of `ros2 run hiro_bc paper_table` (hiro_bc.paper_table, hiro_bc.ros_stages):

  1. `hiro_sim sim` + `hiro_teach recorder` + `hiro_sim wearer`: the virtual wearer
     demonstrates each paper task in TEACH mode, one rosbag2 (MCAP) bag per episode
  2. `hiro_teach episodes`    what was recorded
  3. train                    one behaviour-cloning CNN per task (the paper's protocol) on a
                              reduced schedule (--full-schedule: the paper's 45 x 45, batch 75)
  4. `hiro_sim closed_loop`   lockstep evaluation on held-out seeds: each task's policy, then
                              the baselines (never-step, replay, the wearer) on the same seeds
  5. the table beside the paper's, with Wilson 95 % intervals and N, and its plot

Any failing step stops the demo with a clear message and stops every process it started.
Discovery stays on this machine (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) on a ROS_DOMAIN_ID
of its own.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from hiro_msgs_py.ros_isolation import isolate

isolate("HIRO_DEMO_DOMAIN_ID")  # loopback discovery, a ROS domain of its own (before any ROS import)
ROOT = Path(__file__).resolve().parents[1]

from hiro_bc import paper_protocol as pp  # noqa: E402  (after the discovery settings)
from hiro_bc.paper_table import PaperTable, parser  # noqa: E402
from hiro_bc.ros_stages import run_guarded  # noqa: E402
from hiro_msgs_py.tasks import BC_TASKS  # noqa: E402


def table_args(a: argparse.Namespace) -> argparse.Namespace:
    """The paper_table arguments of this demo."""
    argv = [
        "--out",
        str(a.out),
        "--tasks",
        *a.tasks,
        "--variants",
        *a.variants,
        "--samples-per-task",
        str(a.samples_per_task),
        "--episodes-per-task",
        str(a.eval_episodes),
        "--demo-episodes",
        str(a.demos),
        "--teach-time-mode",
        a.teach_time_mode,
        "--baselines",
        *a.baselines,
        "--step-timeout",
        str(a.step_timeout),
    ]
    args = parser().parse_args(argv + ([] if a.full_schedule else ["--quick"]))
    args.episodes_per_task = a.eval_episodes
    return args


def main(argv: Sequence[str] | None = None) -> int:
    a = parse_args(argv)
    if a.out.exists() and not a.resume:
        shutil.rmtree(a.out)
    table = PaperTable(table_args(a))
    say = table.runner.say
    t0 = time.monotonic()

    def body() -> None:
        schedule = table.schedule
        say(
            f"tasks {a.tasks}: demonstrations until {a.samples_per_task} frames a task, one model per task and "
            f"variant {a.variants}, {schedule.epochs} epochs x {schedule.steps_per_epoch} steps x batch "
            f"{schedule.batch_size}; lockstep evaluation N = {a.eval_episodes} per task"
        )
        print("\n==== step 1: the virtual wearer demonstrates each task (TEACH mode), the recorder records", flush=True)
        table.timed("record", table.record)
        print("\n==== step 2: the recorded episodes", flush=True)
        for task in a.tasks:
            table.runner.run("hiro_teach", "episodes", [str(table.task_root(task))], timeout=120)
        print("\n==== step 3: train one behaviour-cloning CNN per task", flush=True)
        table.timed("train", table.train)
        print("\n==== step 4: lockstep evaluation: the policies and the baselines on held-out seeds", flush=True)
        table.timed("evaluate", table.evaluate)
        print("\n==== step 5: results", flush=True)
        table.timed("report", table.report)
        print((table.out / "bc.md").read_text(), flush=True)
        say(f"done in {time.monotonic() - t0:.0f} s")

    return run_guarded("demo", table.runner, body, "rerun with --resume to continue")


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, default=ROOT / "output" / "demo", help="output folder (replaced)")
    p.add_argument("--tasks", nargs="+", default=list(BC_TASKS), choices=BC_TASKS)
    p.add_argument("--variants", nargs="+", default=["binary"], help="action[-arch[-loss]] (also: ternary)")
    p.add_argument("--demos", type=int, default=2, help="demonstrations recorded per task and round")
    p.add_argument("--samples-per-task", type=int, default=300, help="camera frames of demonstrations per task")
    p.add_argument("--eval-episodes", type=int, default=3, help="lockstep episodes per task (N)")
    p.add_argument("--baselines", nargs="*", default=["never_step"], choices=pp.BASELINES)
    p.add_argument("--full-schedule", action="store_true", help="the paper's 45 epochs x 45 steps, batch 75")
    p.add_argument("--teach-time-mode", default="fast", choices=("realtime", "fast"))
    p.add_argument("--step-timeout", type=float, default=900.0, help="seconds allowed per process step")
    p.add_argument("--resume", action="store_true", help="keep the output folder (every stage is cached)")
    return p.parse_args(argv)


if __name__ == "__main__":
    sys.exit(main())
