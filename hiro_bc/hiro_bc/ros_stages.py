"""Running the suite's executables as separate ROS processes, stage by stage (``make demo`` and
``paper_table`` share it).

``StageRunner`` starts background nodes (``start``: waits for a ready line, fails loudly on
timeout), runs foreground steps (``run``: streams their output, stops them at a deadline or
when a watched node dies), and stops everything it started (``stop_all``).  Executables are
resolved through the ament index as ``ros2 run`` does (``hiro_msgs_py.launch``); packages such
as ``hiro_sim`` are run as processes, never imported, so ``hiro_bc`` does not depend on them
(``hiro_sim`` depends on ``hiro_bc``); without them installed a stage fails with the reason.

``record_demonstrations`` is the teach stage: ``hiro_sim sim`` + ``hiro_teach recorder`` +
``hiro_sim wearer`` (TEACH mode, ``record:=true``): one rosbag2 episode per demonstration in
``session``, exactly as a person wearing the real hand would be recorded.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from hiro_msgs_py import launch


class StageError(RuntimeError):
    """A stage failed; the message says which and why."""


class StageRunner:
    """Processes of one run, their logs under ``logs``, messages prefixed with ``tag``."""

    def __init__(self, logs: Path, tag: str = "demo") -> None:
        self.logs = Path(logs)
        self.tag = tag
        self.procs: list[launch.Process] = []
        self.started = 0
        self.t0 = time.monotonic()

    def say(self, text: str) -> None:
        print(f"[{self.tag} {time.monotonic() - self.t0:6.1f}s] {text}", flush=True)

    def start(self, package: str, exe: str, args: Sequence[str], ready: str, timeout: float = 60.0) -> launch.Process:
        self.started += 1
        log = self.logs / f"{self.started:02d}_{exe}.log"
        self.say(f"starting {package} {exe} (log: {log})")
        try:
            proc = launch.start(package, exe, args, log_path=log, ready=ready, timeout=timeout)
        except launch.LaunchError as err:
            raise StageError(f"{package} {exe} did not start: {err}") from None
        self.procs.append(proc)
        return proc

    def run(
        self,
        package: str,
        exe: str,
        args: Sequence[str],
        timeout: float,
        watch: Sequence[launch.Process] = (),
        indent: str = "    ",
    ) -> None:
        """Run an executable in the foreground, streaming its output, failing on non-zero exit."""
        try:
            path = launch.executable_path(package, exe)
        except launch.LaunchError as err:  # e.g. hiro_sim not installed: paper_table needs it
            raise StageError(str(err)) from None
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
                    sys.stdout.write(indent + raw.decode(errors="replace").replace("\r", "\r" + indent))
                    sys.stdout.flush()
                    for other in watch:
                        if not other.running():
                            raise StageError(f"{other.name} died while {exe} ran; its output:\n{other.tail()}")
                    if time.monotonic() > deadline:
                        raise StageError(f"{package} {exe} took longer than {timeout:.0f} s")
                popen.wait()
            finally:
                overdue.cancel()
                launch.stop_process(popen, timeout=5.0)
        if time.monotonic() > deadline:
            raise StageError(f"{package} {exe} took longer than {timeout:.0f} s")
        if popen.returncode != 0:
            raise StageError(f"{package} {exe} failed with exit code {popen.returncode}")

    def stop(self, proc: launch.Process) -> None:
        code = proc.stop()
        if proc in self.procs:
            self.procs.remove(proc)
        self.say(f"stopped {proc.name} (exit code {code})")

    def stop_all(self) -> None:
        for proc in reversed(self.procs):
            proc.stop()
        self.procs.clear()


def record_demonstrations(
    runner: StageRunner,
    session: Path,
    tasks: Sequence[str],
    episodes_per_task: int,
    seed: int,
    *,
    time_mode: str = "realtime",
    speed: float = 1.0,
    timeout: float = 900.0,
) -> Path:
    """The teach stage: the virtual wearer demonstrates ``episodes_per_task`` episodes of each
    task (seeds from ``seed``), the recorder writes them under ``session``; returns it."""
    session = Path(session)
    sim = runner.start(
        "hiro_sim",
        "sim",
        ["--ros-args", "-p", f"time_mode:={time_mode}", "-p", f"real_time_factor:={speed}"],
        ready=r"sim ready",
    )
    recorder = runner.start(
        "hiro_teach",
        "recorder",
        ["--ros-args", "-p", f"output_dir:={session.parent}", "-p", f"session_name:={session.name}"],
        ready=r"recorder ready",
    )
    try:
        runner.run(
            "hiro_sim",
            "wearer",
            [
                "--ros-args",
                "-p",
                f"tasks:=[{','.join(tasks)}]",
                "-p",
                f"episodes_per_task:={episodes_per_task}",
                "-p",
                f"seed:={seed}",
                "-p",
                "record:=true",
            ],
            timeout=timeout,
            watch=[sim, recorder],
        )
    finally:
        runner.stop(recorder)
        runner.stop(sim)
    return session


def run_guarded(name: str, runner: StageRunner, body: Callable[[], None], resume_hint: str = "") -> int:
    """Run ``body``; exit code 0, or 1 with the failing stage's reason (StageError, or a
    ValueError such as every BcError), 130 on Ctrl-C; every process ``runner`` started is
    stopped in any case."""
    try:
        body()
    except (StageError, ValueError) as err:
        print(f"\n[{name}] FAILED: {err}", file=sys.stderr, flush=True)
        return 1
    except KeyboardInterrupt:
        print(f"\n[{name}] interrupted{'; ' + resume_hint if resume_hint else ''}", file=sys.stderr)
        return 130
    finally:
        runner.stop_all()
    return 0
