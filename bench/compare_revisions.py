"""bench_sim's and bench_driver's figures of two revisions of this repository, measured side by side.

    source env.sh && python bench/compare_revisions.py {sim,driver} [--base REV] [--rounds K]

A refactor must not make ``bench/bench_sim.py``'s or ``bench/bench_driver.py``'s figures worse.
Single runs of those benches on a shared 2-core machine differ by more than the effect sought,
so this script measures both revisions in *one* run, alternately (ABBA order), each round in a
fresh process of that revision's own tree:

* ``REV`` is checked out into a detached worktree (``$TMPDIR/hiro_compare/<rev>``, outside
  this workspace so that colcon does not find its packages twice; reused when present) and
  built there with its own ``tools/build.sh``; the other side is this working tree, or
  ``--new REV`` checked out the same way (a tree that does not change during the run).
* ``sim``: each round runs bench_sim's own measuring functions of that tree (``node_rate``,
  ``replay_step_rate``, ``runner_step_rate``, ``bare_step_rate``), in the same matched pairs as
  bench_sim's figure 1: the ``sim`` node in POSITION holding its pose against a bare loop
  replaying the hold's motor commands, the compiled core against the same replay, and the node
  DISARMED against the bare loop from the keyframe.  Each figure is already a ratio against a
  baseline measured in the same process a moment before, so the machine's load cancels to
  first order; the ABBA alternation cancels its drift.  The compiled core's figure of
  bench_sim compares two *different* stretches of physics (the runner holds on from where it
  was, the replay starts each time from one saved state), and MuJoCo's cost per step depends
  on the contacts of the stretch (it was above 1 before the refactor: faster than the bare
  physics).  ``batched_vs_own_replay`` removes that: two runners settled alike, one run tick
  by tick to record its commands, the other timed in batches of 50, then those commands
  replayed from the second's start state; all three end in the same state (asserted), so the
  physics is identical and the ratio is the cost of the control code and of the batch's
  bookkeeping alone.
* ``driver``: each round runs that tree's ``bench/bench_driver.py --quick`` and reads its
  printed figures (the same lines in both revisions): STATE frames parsed as a share of the
  wire limit, round-trip p99 (wire-paced and at the 1 kHz stream), joint_states received as a
  share of 200 Hz, control jitter against the bare loop, PWM-zero latency, the driver's CPU.
* Printed: per revision the median and range of each figure over the rounds, and the new /
  base ratio of the medians.  JSON in ``output/bench/compare_revisions_<bench>.json``.

Exit code 1 when a round measured nothing (a child failed or printed no figures).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench_report import fail

from hiro_msgs_py.ros_isolation import isolate

isolate("HIRO_BENCH_DOMAIN_ID")  # children inherit this domain

from hiro_msgs_py.launch import stop_process  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SIM_FIGURES = ("hold_node_vs_replay", "hold_batched_vs_replay", "rest_node_vs_bare", "batched_vs_own_replay")

DRIVER_FIGURES: dict[str, str] = {
    "state_frames_pct_of_wire": r"\[1\] STATE frames parsed .*?= *([\d.]+) % of the",
    "round_trip_wire_p99_ms": r"\[2\] round trip, wire-paced .*?p99 ([\d.]+) ms",
    "round_trip_1khz_p99_ms": r"\[2\] round trip, 1 kHz stream .*?p99 ([\d.]+) ms",
    "joint_states_pct_of_200hz": r"\[3\] joint_states received .*?= *([\d.]+) % of",
    "jitter_vs_bare_x": r"\[4\] control jitter p99 .*?= ([\d.]+) x",
    "pwm_zero_median_ms": r"\[5\] PWM zero after commands stop +median ([\d.]+) ms",
    "driver_cpu_pct": r"\[6\] CPU +driver ([\d.]+) %",
}
"""bench_driver's printed figures (the same format in every revision since issue 14's base)."""

# Runs inside one tree, with that tree's env.sh sourced: bench_sim's own functions (which moved
# to sim_baselines.py in later revisions).
PROBE = r"""
import json, statistics, sys
sys.path.insert(0, "bench")
sys.argv = ["probe"]
import bench_sim as B
try:
    import sim_baselines as S
except ImportError:
    S = B
secs, rounds = float(sys.argv_secs), int(sys.argv_rounds)
quiet = ["camera_rate_hz:=0.0", "publish_rate_hz:=10.0", "clock_rate_hz:=10.0",
         "aux_rate_hz:=10.0", "fast_batch_max_s:=0.1"]
med = statistics.median
bares = []
rates, dt = B.node_rate(secs, quiet, position=False,
                        between=lambda: bares.append(S.bare_step_rate(secs / rounds)), rounds=rounds)
rest = med(r / dt / b for r, b in zip(rates, bares))
replays, batched = [], []
def baselines():
    batched.append(S.runner_step_rate(secs / rounds, batched=True))
    replays.append(S.replay_step_rate(secs / rounds))
rates, dt = B.node_rate(secs, quiet, position=True, between=baselines, rounds=rounds)
out = {"hold_node_vs_replay": med(r / dt / p for r, p in zip(rates, replays)),
       "hold_batched_vs_replay": med(b / p for b, p in zip(batched, replays)),
       "rest_node_vs_bare": rest}

# The compiled core against a replay of its *own* trajectory: two runners settled alike, A run
# tick by tick to record its commands, B timed in batches of 50, then the commands replayed from
# B's start state; all three must end in the same state (asserted), so the physics is the same
# and the ratio is the cost of the control code and the batch's bookkeeping alone.
import mujoco, time
import numpy as np
from hiro_driver.controller import Mode
from hiro_sim.batch import MJ_STEP_ADDRESS
from hiro_sim.sim_runner import BATCH_MAX_TICKS, HandSimRunner
from hiro_sim.simulation import Simulation
def settled():
    sim = Simulation("cup", 1)
    r = HandSimRunner(sim)
    r.set_mode(Mode.POSITION)
    while sim.time < S.SETTLE_S:
        r.run_ticks(BATCH_MAX_TICKS)
    return r
A, B = settled(), settled()
assert np.array_equal(A.sim.data.qpos, B.sim.data.qpos), "two runners settled differently"
kernel = S._replay_kernel()
m, spt, ticks = B.sim.model, B.steps_per_tick, 2000
replay = mujoco.MjData(m)
kernel(MJ_STEP_ADDRESS, m._address, replay._address, np.zeros((1, m.nu)), replay.ctrl)  # compile
own = []
for _ in range(3 * rounds):
    start = mujoco.MjData(m)
    mujoco.mj_copyData(start, m, B.sim.data)
    cmds = np.empty((ticks, m.nu))
    for i in range(ticks):
        A.run_ticks(1)
        cmds[i] = A.sim.data.ctrl
    cmds = np.repeat(cmds, spt, axis=0)
    t0 = time.perf_counter()
    done = 0
    while done < ticks:
        done += B.run_ticks(min(50, ticks - done))
    t_batched = time.perf_counter() - t0
    mujoco.mj_copyData(replay, m, start)
    t0 = time.perf_counter()
    kernel(MJ_STEP_ADDRESS, m._address, replay._address, cmds, replay.ctrl)
    t_replay = time.perf_counter() - t0
    assert np.array_equal(A.sim.data.qpos, B.sim.data.qpos), "batched and tick-by-tick runs differ"
    assert np.array_equal(replay.qpos, B.sim.data.qpos), "the replay left the core's trajectory"
    own.append(t_replay / t_batched)
out["batched_vs_own_replay"] = med(own)
print("FIGURES " + json.dumps(out))
"""


def clean_env() -> dict[str, str]:
    """This process's environment without this workspace's install space and scripts on its
    search paths, so that a child that sources another tree's ``env.sh`` imports that tree's
    code only.  The venv's entries stay (both trees use this venv; the ROS wheels' start-up
    hook keeps its ``LD_LIBRARY_PATH`` additions)."""
    mine = tuple(str(ROOT / part) for part in ("install", "build", "bin"))
    env = {k: v for k, v in os.environ.items() if k != "VIRTUAL_ENV"}
    paths = ("PATH", "AMENT_PREFIX_PATH", "CMAKE_PREFIX_PATH", "COLCON_PREFIX_PATH", "PYTHONPATH", "LD_LIBRARY_PATH")
    for key in paths:
        if key in env:
            env[key] = os.pathsep.join(p for p in env[key].split(os.pathsep) if p and not p.startswith(mine))
    return env


def git(*args: str) -> str:
    return subprocess.run(["git", "-C", str(ROOT), *args], check=True, capture_output=True, text=True).stdout.strip()


def prepare_tree(rev: str) -> Path:
    """A built worktree of ``rev`` (reused when its build stamp is present)."""
    sha = git("rev-parse", "--verify", f"{rev}^{{commit}}")
    tree = Path(tempfile.gettempdir()) / "hiro_compare" / sha[:12]
    if not (tree / "install" / ".hiro-build").exists():
        if not tree.exists():
            tree.parent.mkdir(parents=True, exist_ok=True)
            git("worktree", "add", "--detach", str(tree), sha)
        for venv in (".venv", ".venv-lerobot"):
            if (ROOT / venv).exists() and not (tree / venv).exists():
                (tree / venv).symlink_to(ROOT / venv)
        print(f"building {sha[:12]} in {tree} ...", flush=True)
        subprocess.run(["tools/build.sh"], cwd=tree, env=clean_env(), check=True, stdout=subprocess.DEVNULL)
        (tree / "install" / ".hiro-build").touch()
    return tree


def run_in(tree: Path, command: str, extra_env: dict[str, str]) -> tuple[int, str, str]:
    """``command`` in ``tree`` with that tree's ``env.sh`` sourced (and none of this one's), in
    a process group of its own that is stopped whatever happens here (a bench starts nodes).
    Returns (exit code, stdout, stderr)."""
    proc = subprocess.Popen(
        ["bash", "-c", f"source env.sh >/dev/null && exec {command}"],
        cwd=tree,
        env={**clean_env(), **extra_env},
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        out, err = proc.communicate(timeout=900)
    finally:
        stop_process(proc)
    return proc.returncode, out, err


def measure_sim(tree: Path, seconds: float, rounds: int) -> dict[str, float]:
    probe = PROBE.replace("sys.argv_secs", repr(seconds)).replace("sys.argv_rounds", repr(rounds))
    code, out, err = run_in(tree, 'python -c "$HIRO_PROBE"', {"HIRO_PROBE": probe})
    for line in out.splitlines():
        if line.startswith("FIGURES "):
            return {k: float(v) for k, v in json.loads(line[len("FIGURES ") :]).items()}
    fail(f"{tree.name}: no figures (exit {code}):\n{out[-2000:]}\n{err[-3000:]}")
    raise AssertionError("unreachable")


def measure_driver(tree: Path) -> dict[str, float]:
    code, out, err = run_in(tree, "python bench/bench_driver.py --quick", {})
    figs: dict[str, float] = {}
    for key, pattern in DRIVER_FIGURES.items():
        found = re.search(pattern, out)
        if found is None:
            fail(f"{tree.name}: no {key} (exit {code}):\n{out[-2000:]}\n{err[-2000:]}")
        figs[key] = float(found.group(1))
    return figs


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("bench", choices=("sim", "driver"), help="which bench's figures")
    parser.add_argument("--base", default="80032ce", help="the other revision (default: before issue 14's refactor)")
    parser.add_argument("--new", default="", help="this side's revision (default: this working tree)")
    parser.add_argument("--rounds", type=int, default=6, help="rounds per revision (ABBA order)")
    parser.add_argument("--seconds", type=float, default=3.0, help="sim: node seconds per pair within a round")
    parser.add_argument("--inner", type=int, default=2, help="sim: node/baseline alternations within a round")
    args = parser.parse_args(argv)
    trees = {"base": prepare_tree(args.base), "new": prepare_tree(args.new) if args.new else ROOT}
    print(
        f"compare_revisions {args.bench}: base {args.base} vs {args.new or 'this tree'}, "
        f"{args.rounds} rounds each (ABBA), "
        f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores",
        flush=True,
    )
    if args.bench == "sim":
        figures: tuple[str, ...] = SIM_FIGURES

        def measure(tree: Path) -> dict[str, float]:
            return measure_sim(tree, args.seconds, args.inner)

        measure_sim(trees["base"], 1.0, 1)  # warm both trees' compiled-kernel caches before timing
        measure_sim(trees["new"], 1.0, 1)
    else:
        figures = tuple(DRIVER_FIGURES)
        measure = measure_driver
    results: dict[str, list[dict[str, float]]] = {"base": [], "new": []}
    t0 = time.monotonic()
    for i in range(args.rounds):
        order = ("base", "new") if i % 2 == 0 else ("new", "base")
        for side in order:
            figs = measure(trees[side])
            results[side].append(figs)
            print(f"  round {i + 1} {side:4s}: " + "  ".join(f"{k} {v:.4g}" for k, v in figs.items()), flush=True)
    summary: dict[str, dict[str, float]] = {}
    print(f"medians over {args.rounds} rounds ({time.monotonic() - t0:.0f} s), load average {os.getloadavg()[0]:.2f}:")
    for key in figures:
        b = [r[key] for r in results["base"]]
        n = [r[key] for r in results["new"]]
        mb, mn = statistics.median(b), statistics.median(n)
        summary[key] = {"base": mb, "new": mn, "new_over_base": mn / mb}
        print(
            f"  {key:26s} base {mb:8.4g} [{min(b):.4g}..{max(b):.4g}]   new {mn:8.4g} "
            f"[{min(n):.4g}..{max(n):.4g}]   new/base {mn / mb:.3f}"
        )
    out = ROOT / "output" / "bench" / f"compare_revisions_{args.bench}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    record = {"bench": args.bench, "base": args.base, "new": args.new or "working tree"}
    record |= {"rounds": results, "summary": summary}
    out.write_text(json.dumps(record, indent=2))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
