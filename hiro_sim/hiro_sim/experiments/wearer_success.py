"""Count the virtual wearer's successes per task, in-process (pure; no ROS).

    python -m hiro_sim.experiments.wearer_success [--tasks cup foam_grasp ...] [--seeds 1-10]

For each task and seed: a fresh episode on ``HandSimRunner(Simulation(task))`` in TEACH with
``VirtualWearer(task, seed)`` (``hiro_sim.wearer.run_episode``); prints one line per episode
(the task detector's detail) and a Markdown table of successes per task.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from hiro_msgs_py.tasks import BC_TASKS
from hiro_sim.sim_runner import HandSimRunner
from hiro_sim.simulation import Simulation
from hiro_sim.tasks import TASKS
from hiro_sim.wearer import EpisodeResult, VirtualWearer, run_episode


def parse_seeds(text: str) -> list[int]:
    """``"1-10"`` or ``"1,4,7"`` -> seeds (each >= 1)."""
    seeds: list[int] = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        seeds.extend(range(int(lo), int(hi or lo) + 1))
    if not seeds or min(seeds) < 1:
        raise ValueError(f"seeds must be >= 1, got {text!r}")
    return seeds


def count_successes(task: str, seeds: Sequence[int]) -> list[EpisodeResult]:
    """Run one in-process wearer episode of ``task`` per seed."""
    runner = HandSimRunner(Simulation(task, seed=seeds[0]))
    results = []
    for seed in seeds:
        runner.reset(task, seed)
        results.append(run_episode(runner, VirtualWearer(task, seed)))
    return results


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", default=list(BC_TASKS), choices=sorted(TASKS))
    parser.add_argument("--seeds", default="1-10", help="e.g. 1-10 or 1,2,5 (default 1-10)")
    args = parser.parse_args(argv)
    try:
        seeds = parse_seeds(args.seeds)
    except ValueError as err:
        parser.error(str(err))
    rows = []
    for task in args.tasks:
        results = count_successes(task, seeds)
        for r in results:
            print(f"{task} seed {r.seed}: {'success' if r.success else 'failure'} ({r.detail})", flush=True)
        rows.append((task, sum(r.success for r in results), len(results)))
    print("\n| task | wearer successes |\n| --- | --- |")
    for task, ok, n in rows:
        print(f"| {task} | {ok}/{n} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
