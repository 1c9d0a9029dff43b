"""Fig. 9 of the paper, method 1 (teach and replay), in-process (pure: no ROS).

For each object and seed:

1. **Teach.** The hand in TEACH (motors passive), the virtual wearer (``hiro_sim.wearer``)
   demonstrates the task through the glove while the rail lowers the hand onto the object
   and lifts it; the joints are recorded as the recorder records ``joint_states``: the
   potentiometer reading (``HandSimRunner.measured``), at ``RECORD_RATE_HZ``.
2. **Replay.** The scene is reset to the same object pose; the hand in POSITION, the recorded
   joints are streamed as the driver's targets with their original timing (what
   ``hiro_teach replay`` publishes on ``joint_command``), through the driver's PID; the rail
   runs the same scripted profile (on the rig the rail is part of the set-up, not of the
   demonstration).
3. **Score.** The task's success detector scores the replay (grasped and held: lifted
   > 20 mm for 2 s; tennis ball: turned > 30 deg for 1 s).

``tests/test_teach_replay_ros.py`` runs the same teach and replay through ROS (sim, recorder,
wearer and replay nodes as processes, a real bag) for one object.

    ros2 run hiro_sim teach_replay --out results/ [--tasks toy_ball box] [--seeds 1-10]
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import numpy as np

from hiro_driver.controller import Mode
from hiro_sim.experiments.report import new_figure, save_figure, seeds_option, write_table
from hiro_sim.sim_runner import HandSimRunner
from hiro_sim.simulation import Simulation
from hiro_sim.wearer import VirtualWearer, run_episode

FIG9_TASKS: Final[tuple[str, ...]] = ("glue_bottle", "toy_ball", "box", "tongs", "key", "tennis_ball_rotate")
"""Fig. 9's objects that are simulator tasks (the keyboard is ``typing``)."""
RECORD_RATE_HZ: Final[float] = 100.0
"""Rate of the recorded joint states used by the replay, Hz (the wearer's command rate)."""


@dataclass(frozen=True)
class Recording:
    """A demonstration: times ``(N,)`` s from the episode start and joints ``(N, 15)`` rad."""

    times: np.ndarray
    joints: np.ndarray
    demo_success: bool
    demo_detail: str


@dataclass(frozen=True)
class ReplayOutcome:
    task: str
    seed: int
    demo_success: bool
    success: bool
    detail: str
    rms_deg: float


def teach(runner: HandSimRunner, task: str, seed: int) -> Recording:
    """The wearer's demonstration of ``task`` (seed ``seed``), recorded."""
    runner.reset(task, seed)
    trace: list[tuple[float, np.ndarray, float]] = []
    result = run_episode(runner, VirtualWearer(task, seed), RECORD_RATE_HZ, trace=trace)
    times = np.array([t for t, _, _ in trace])
    joints = np.stack([q for _, q, _ in trace])
    return Recording(times, joints, result.success, result.detail)


def replay(runner: HandSimRunner, task: str, seed: int, rec: Recording) -> tuple[bool, str, float]:
    """Replay ``rec`` through the PID on a fresh episode of the same pose; (success, detail,
    RMS tracking error over all joints in degrees)."""
    runner.reset(task, seed)
    sim = runner.sim
    rail = VirtualWearer(task, seed).rail
    runner.set_mode(int(Mode.POSITION))
    t0 = sim.time
    err = []
    period = 1.0 / RECORD_RATE_HZ
    for k, q in enumerate(rec.joints):
        # A reading at an end stop can sit a count beyond the limit: the target is the limit.
        runner.controller.set_joint_targets(runner.controller.limits.clip(q), sim.time)
        sim.set_rail_target(float(rail.target(float(rec.times[k]))))
        runner.run_for(period, keep_alive=False)
        if k + 1 < len(rec.joints):
            err.append(runner.measured - rec.joints[k + 1])
    while sim.time - t0 < rail.duration:
        sim.set_rail_target(float(rail.target(sim.time - t0)))
        runner.run_for(period)
    status = sim.task_status()
    rms = float(np.degrees(np.sqrt(np.mean(np.square(err))))) if err else float("nan")
    return bool(status.success), status.detail, rms


def run_task(task: str, seeds: Sequence[int]) -> list[ReplayOutcome]:
    runner = HandSimRunner(Simulation(task, seed=seeds[0]))
    out = []
    for seed in seeds:
        rec = teach(runner, task, seed)
        ok, detail, rms = replay(runner, task, seed, rec)
        out.append(ReplayOutcome(task, seed, rec.demo_success, ok, detail, rms))
        print(
            f"[teach_replay] {task} seed {seed}: demo {'ok' if rec.demo_success else 'FAILED'}, "
            f"replay {'ok' if ok else 'FAILED'} ({detail}; tracking rms {rms:.2f} deg)",
            flush=True,
        )
    return out


@dataclass(frozen=True)
class TeachReplayResult:
    outcomes: list[ReplayOutcome]
    markdown: str
    files: list[Path]

    def successes(self, task: str) -> int:
        return sum(o.success for o in self.outcomes if o.task == task)


def run(
    out: Path,
    tasks: Sequence[str] = FIG9_TASKS,
    seeds: Sequence[int] = tuple(range(1, 11)),
    command: str = "ros2 run hiro_sim teach_replay",
) -> TeachReplayResult:
    outcomes = [o for task in tasks for o in run_task(task, seeds)]
    rows: list[list[object]] = []
    for task in tasks:
        mine = [o for o in outcomes if o.task == task]
        rows.append(
            [
                task,
                f"{sum(o.demo_success for o in mine)}/{len(mine)}",
                f"{sum(o.success for o in mine)}/{len(mine)}",
                round(float(np.nanmean([o.rms_deg for o in mine])), 2),
                "shown (Fig. 9)",
            ]
        )
    notes = (
        f"Seeds {seeds[0]}-{seeds[-1]}; in-process (HandSimRunner: the driver's PID, potentiometer model and "
        f"the MuJoCo scene); demonstration recorded at {RECORD_RATE_HZ:.0f} Hz and replayed with its "
        f"timing; success = the task's detector on the replay.  Command: `{command}`."
    )
    header = ["object", "demonstrations ok", "replays ok", "tracking rms (deg)", "paper"]
    csv_path, md_path = write_table(out, "teach_replay", header, rows, "Fig. 9: teach and replay", notes)
    fig, ax = new_figure(1, width=8.0)
    n = len(seeds)
    x = np.arange(len(tasks))
    ax.bar(x - 0.2, [sum(o.demo_success for o in outcomes if o.task == t) / n for t in tasks], 0.4, label="demo")
    ax.bar(x + 0.2, [sum(o.success for o in outcomes if o.task == t) / n for t in tasks], 0.4, label="replay")
    ax.set_xticks(x, list(tasks), rotation=30)
    ax.set(ylabel=f"success rate over {n} seeds", ylim=(0, 1.05), title="Fig. 9: teach (wearer) and replay (PID)")
    ax.legend()
    files = [csv_path, md_path, save_figure(fig, out, "teach_replay")]
    return TeachReplayResult(outcomes, md_path.read_text(), files)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("results"))
    parser.add_argument("--tasks", nargs="+", default=list(FIG9_TASKS), choices=FIG9_TASKS)
    parser.add_argument("--seeds", default="1-10", help="e.g. 1-10 or 1,2,5 (default 1-10)")
    args = parser.parse_args(argv)
    seeds = seeds_option(parser, args.seeds)
    command = "ros2 run hiro_sim teach_replay " + " ".join(sys.argv[1:] if argv is None else argv)
    result = run(args.out, args.tasks, seeds, command.strip())
    print(result.markdown)
    return 0


if __name__ == "__main__":
    sys.exit(main())
