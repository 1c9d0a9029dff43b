"""`make demo`: the simulated teach -> record -> train -> deploy loop of the HIRO Hand.

Every step runs the project's installed executables as separate ROS processes, exactly as a
user would with `ros2 run` (resolved through the ament index by hiro_msgs_py.launch):

  1. `hiro_sim sim`           the MuJoCo hand on its rail, camera and the paper's objects
  2. `hiro_teach recorder`    one rosbag2 (MCAP) bag per demonstration episode
  3. `hiro_sim wearer`        the virtual wearer demonstrates each paper task in TEACH mode
  4. `hiro_teach episodes`    what was recorded
  5. `hiro_bc train`          the behaviour-cloning CNN (reduced schedule; --full-schedule = paper)
  6. `hiro_bc policy` + `hiro_sim closed_loop`  the policy drives the simulated hand; the
                              simulator's success detector scores each episode, and the same
                              episodes are scored with a policy that never steps (baseline)

Prints the success table beside the paper's and writes the loss curve and a success-rate plot
under the output folder.  Any failing step stops the demo with a clear message and stops every
process it started.  Discovery stays on this machine (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST)
on a ROS_DOMAIN_ID of its own.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path

from hiro_msgs_py.ros_isolation import isolate

isolate("HIRO_DEMO_DOMAIN_ID")  # loopback discovery, a ROS domain of its own (before any ROS import)
ROOT = Path(__file__).resolve().parents[1]

from hiro_msgs_py import launch  # noqa: E402  (after the discovery settings)
from hiro_msgs_py.tasks import BC_TASKS  # noqa: E402

REDUCED_EPOCHS, REDUCED_STEPS = 6, 15
"""The reduced training schedule (a 2-core CPU); the paper's is 45 epochs x 45 steps."""
PAPER_EPOCHS, PAPER_STEPS = 45, 45


class DemoError(RuntimeError):
    """A demo step failed; the message says which and why."""


class Demo:
    def __init__(self, args: argparse.Namespace) -> None:
        self.args = args
        self.out: Path = args.out.resolve()
        self.logs = self.out / "logs"
        self.procs: list[launch.Process] = []
        self.started = 0
        self.t0 = time.monotonic()
        self.step_no = 0

    # -- output ------------------------------------------------------------------------------
    def say(self, text: str) -> None:
        print(f"[demo {time.monotonic() - self.t0:6.1f}s] {text}", flush=True)

    def step(self, title: str) -> None:
        self.step_no += 1
        print(f"\n==== step {self.step_no}: {title}", flush=True)

    # -- processes ---------------------------------------------------------------------------
    def start(self, package: str, exe: str, args: Sequence[str], ready: str, timeout: float = 60.0) -> launch.Process:
        self.started += 1
        log = self.logs / f"{self.started:02d}_{exe}.log"
        self.say(f"starting {package} {exe} (log: {log.relative_to(self.out.parent)})")
        try:
            proc = launch.start(package, exe, args, log_path=log, ready=ready, timeout=timeout)
        except launch.LaunchError as err:
            raise DemoError(f"{package} {exe} did not start: {err}") from None
        self.procs.append(proc)
        return proc

    def run(
        self, package: str, exe: str, args: Sequence[str], timeout: float, watch: Sequence[launch.Process] = ()
    ) -> None:
        """Run an executable in the foreground, streaming its output, failing on non-zero exit."""
        path = launch.executable_path(package, exe)
        self.say(f"running {package} {exe} {' '.join(args)}")
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        # binary pipe: progress bars end their updates with '\r', which text mode would turn
        # into one line per update; passed through as they are, a terminal redraws them in place
        with subprocess.Popen(
            [str(path), *args],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            env=env,
            start_new_session=True,
        ) as popen:
            # A step that hangs silently is stopped at its deadline too (the loop below only
            # runs when the step prints).
            overdue = threading.Timer(timeout, launch.stop_process, (popen, signal.SIGINT, 5.0))
            overdue.start()
            deadline = time.monotonic() + timeout
            try:
                assert popen.stdout is not None
                for raw in popen.stdout:
                    sys.stdout.write("    " + raw.decode(errors="replace").replace("\r", "\r    "))
                    sys.stdout.flush()
                    for other in watch:
                        if not other.running():
                            raise DemoError(f"{other.name} died while {exe} ran; its output:\n{other.tail()}")
                    if time.monotonic() > deadline:
                        raise DemoError(f"{package} {exe} took longer than {timeout:.0f} s")
                popen.wait()
            finally:
                overdue.cancel()
                launch.stop_process(popen, timeout=5.0)
        if time.monotonic() > deadline:
            raise DemoError(f"{package} {exe} took longer than {timeout:.0f} s")
        if popen.returncode != 0:
            raise DemoError(f"{package} {exe} failed with exit code {popen.returncode}")

    def stop(self, proc: launch.Process) -> None:
        code = proc.stop()
        if proc in self.procs:
            self.procs.remove(proc)
        self.say(f"stopped {proc.name} (exit code {code})")

    def stop_all(self) -> None:
        for proc in reversed(self.procs):
            proc.stop()
        self.procs.clear()

    # -- the loop ----------------------------------------------------------------------------
    def main(self) -> None:
        a = self.args
        if self.out.exists() and not a.resume:
            shutil.rmtree(self.out)
        self.logs.mkdir(parents=True, exist_ok=True)
        tasks = list(a.tasks)
        epochs, steps = (PAPER_EPOCHS, PAPER_STEPS) if a.full_schedule else (a.epochs, a.steps)
        self.say(
            f"output folder {self.out}; ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']}, "
            f"discovery {os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE']}"
        )
        self.say(
            f"tasks {tasks}: {a.demos} demonstrations and {a.eval_episodes} evaluation "
            f"episodes each; training {epochs} epochs x {steps} steps"
            f"{' (the paper schedule)' if a.full_schedule else ' (reduced; --full-schedule for the paper)'}"
        )
        session = self.out / "bags" / "demo_session"

        self.step("start the simulator and the recorder")
        sim = self.start(
            "hiro_sim",
            "sim",
            ["--ros-args", "-p", f"time_mode:={a.teach_time_mode}", "-p", f"real_time_factor:={a.teach_speed}"],
            ready=r"sim ready",
        )
        recorder = self.start(
            "hiro_teach",
            "recorder",
            ["--ros-args", "-p", f"output_dir:={session.parent}", "-p", f"session_name:={session.name}"],
            ready=r"recorder ready",
        )

        self.step("the virtual wearer demonstrates each task (TEACH mode), the recorder records")
        self.run(
            "hiro_sim",
            "wearer",
            [
                "--ros-args",
                "-p",
                f"tasks:=[{','.join(tasks)}]",
                "-p",
                f"episodes_per_task:={a.demos}",
                "-p",
                f"seed:={a.seed}",
                "-p",
                "record:=true",
            ],
            timeout=a.step_timeout,
            watch=[sim, recorder],
        )
        self.stop(recorder)
        self.stop(sim)

        self.step("the recorded episodes")
        self.run("hiro_teach", "episodes", [str(session)], timeout=120)

        self.step("train the behaviour-cloning CNN on the demonstrations")
        train_dir = self.out / "train"
        self.run(
            "hiro_bc",
            "train",
            [
                "--data",
                str(session),
                "--out",
                str(train_dir),
                "--epochs",
                str(epochs),
                "--steps-per-epoch",
                str(steps),
                "--threads",
                "2",
                "--seed",
                str(a.seed),
                "--cache-dir",
                str(self.out / "cache"),
            ],
            timeout=a.step_timeout,
        )
        checkpoint = train_dir / "best.pt"
        if not checkpoint.is_file():
            raise DemoError(f"training wrote no checkpoint at {checkpoint}")

        self.step("deploy: the policy drives the simulated hand from its camera")
        eval_dir = self.out / "evaluation"
        sim = self.start("hiro_sim", "sim", ["--ros-args", "-p", "time_mode:=realtime"], ready=r"sim ready")
        self.run(
            "hiro_sim",
            "closed_loop",
            [
                "--ros-args",
                "-p",
                f"checkpoint:={checkpoint}",
                "-p",
                f"tasks:=[{','.join(tasks)}]",
                "-p",
                f"episodes_per_task:={a.eval_episodes}",
                "-p",
                f"seed:={a.seed + 1000}",
                "-p",
                f"output_dir:={eval_dir}",
                "-p",
                "baseline:=true",
            ],
            timeout=a.step_timeout,
            watch=[sim],
        )
        self.stop(sim)

        self.step("results")
        table = eval_dir / "success.md"
        if not table.is_file():
            raise DemoError(f"the evaluation wrote no success table at {table}")
        print(table.read_text(), flush=True)
        for name in ("train/loss.png", "evaluation/success.png"):
            path = self.out / name
            self.say(f"{'wrote' if path.is_file() else 'MISSING'} {path}")
        self.say(f"done in {time.monotonic() - self.t0:.0f} s")


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, default=ROOT / "output" / "demo", help="output folder (replaced)")
    p.add_argument("--tasks", nargs="+", default=list(BC_TASKS), choices=BC_TASKS)
    p.add_argument("--demos", type=int, default=3, help="demonstrations per task")
    p.add_argument("--eval-episodes", type=int, default=2, help="closed-loop episodes per task")
    p.add_argument("--epochs", type=int, default=REDUCED_EPOCHS)
    p.add_argument("--steps", type=int, default=REDUCED_STEPS, help="training steps per epoch")
    p.add_argument("--full-schedule", action="store_true", help="the paper's 45 epochs x 45 steps")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--teach-time-mode", default="realtime", choices=("realtime", "fast"))
    p.add_argument("--teach-speed", type=float, default=1.0, help="real-time factor while teaching")
    p.add_argument("--step-timeout", type=float, default=900.0, help="seconds allowed per step")
    p.add_argument("--resume", action="store_true", help="keep the output folder")
    return p.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> int:
    demo = Demo(parse_args(argv))
    try:
        demo.main()
    except DemoError as err:
        print(f"\n[demo] FAILED at step {demo.step_no}: {err}", file=sys.stderr, flush=True)
        return 1
    except KeyboardInterrupt:
        print("\n[demo] interrupted", file=sys.stderr)
        return 130
    finally:
        demo.stop_all()
    return 0


if __name__ == "__main__":
    sys.exit(main())
