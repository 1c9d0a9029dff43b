"""Soak of the whole pipeline as a user runs it (run: ``source env.sh && python bench/soak.py``).

Every node is an installed executable in its own process, over real DDS (loopback, a ROS
domain of its own):

* ``hiro_sim sim`` in realtime (camera, joint states, the paper's objects);
* ``hiro_teach recorder`` recording back-to-back episodes, driven by the virtual
  ``hiro_sim wearer`` with ``record:=true`` (the paper's five tasks in turn, TEACH mode);
* ``hiro_bc policy`` on the camera, with a checkpoint that ``hiro_bc train`` wrote after real
  training steps on synthetic demonstration bags (``hiro_bc.synthetic``, written first);
* ``hiro_kinematics fk_server`` on ``joint_states``.

Every ``SAMPLE_PERIOD_S`` the RSS, open fds and threads of each node's process group are read
from ``/proc``.  Goals: each grows < ``GROWTH_GOAL`` from minute 1 (start-up, JIT and allocator
warm-up) to the end (medians of ``WINDOW`` samples); 0 messages dropped or lost on the recorded
topics (all reliable end to end, the camera too: the simulator offers ``CAMERA_PUBLISHER_QOS``),
by the recorder's ``/diagnostics`` (per episode and topic), each bag's ``hiro.dropped_count`` /
``hiro.dds_lost_count``, and the header stamps of the fixed-rate streams (``GAP_TOPICS``);
every episode bag reads back whole with ``hiro_teach.bag_io`` (each message deserialised).

Prints a table, writes the figures to ``output/bench/soak.json`` (``bench_report``), and exits
non-zero when a goal is missed, a node died, or nothing was measured.  ``--minutes 30`` is the
issue's soak; ``tests/test_soak.py`` runs ``--minutes 2``.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from hiro_msgs_py.ros_isolation import isolate

isolate("HIRO_BENCH_DOMAIN_ID")  # loopback discovery, a ROS domain of its own (before any ROS import)

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_report import OUTPUT_DIR, BenchReport, Figure, fail  # noqa: E402
from proc_sampling import Usage, sample_group  # noqa: E402
from soak_bags import GAP_TOPICS, BagCheck, check_session  # noqa: E402
from soak_metrics import WARMUP_S, WINDOW, DiagnosticsLog, growth  # noqa: E402

from hiro_msgs_py import launch  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SAMPLE_PERIOD_S = 10.0
GROWTH_GOAL = 0.05
"""Largest allowed growth of RSS, open fds and threads from minute 1 to the end (fraction)."""
TRAIN_ARGS = [
    "--epochs",
    "1",
    "--steps-per-epoch",
    "3",
    "--batch-size",
    "8",
    "--threads",
    "1",
    "--no-progress",
    "--seed",
    "0",
]


# -- this process's node on /diagnostics ------------------------------------------------------


class Listener:
    """This process's node: /diagnostics, and a raw count of fk_server's fingertip poses."""

    def __init__(self, log: DiagnosticsLog) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PoseArray
        from rclpy.executors import SingleThreadedExecutor

        from hiro_msgs_py import topics
        from hiro_msgs_py.qos import DIAGNOSTICS_QOS, STATE_QOS, to_rclpy

        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("soak_listener", context=self.context)
        self.poses = 0
        self.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diag, to_rclpy(DIAGNOSTICS_QOS))
        self.node.create_subscription(PoseArray, topics.FINGERTIP_POSES, self._on_poses, to_rclpy(STATE_QOS), raw=True)
        self.log = log
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self._spin, name="soak-listener", daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        while self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.1)
            except Exception:  # noqa: BLE001 (shut down while spinning)
                return

    def _on_diag(self, msg: object) -> None:
        for status in msg.status:  # type: ignore[attr-defined]
            self.log.note(
                status.name,
                status.level[0] if isinstance(status.level, bytes) else int(status.level),
                {kv.key: kv.value for kv in status.values},
            )

    def _on_poses(self, _raw: bytes) -> None:
        self.poses += 1

    def close(self) -> None:
        import rclpy

        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
        self.thread.join(5.0)


# -- the soak -----------------------------------------------------------------------------------


def train_checkpoint(work: Path) -> Path:
    """A real checkpoint: ``hiro_bc train`` on synthetic demonstration bags (real steps)."""
    from hiro_bc import synthetic

    data = synthetic.write_session(work / "synthetic", n_episodes=3, n_frames=30)
    run = work / "train"
    cmd = [
        str(launch.executable_path("hiro_bc", "train")),
        "--data",
        str(data),
        "--out",
        str(run),
        "--cache-dir",
        str(work / "cache"),
        *TRAIN_ARGS,
    ]
    done = subprocess.run(
        cmd,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        stdin=subprocess.DEVNULL,
        timeout=900,
        start_new_session=True,
    )
    (work / "train.log").write_text(done.stdout)
    checkpoint = run / "best.pt"
    if done.returncode != 0 or not checkpoint.is_file():
        fail(f"hiro_bc train exited {done.returncode} without {checkpoint}:\n{done.stdout[-3000:]}")
    return checkpoint


@dataclass
class Soak:
    minutes: float
    work: Path
    procs: dict[str, launch.Process] = field(default_factory=dict)
    times: list[float] = field(default_factory=list)
    samples: dict[str, list[Usage]] = field(default_factory=dict)
    listener: Listener | None = None

    def start(
        self, package: str, exe: str, args: Sequence[str], ready: str | None, timeout: float = 120.0
    ) -> launch.Process:
        try:
            proc = launch.start(
                package, exe, args, log_path=self.work / "logs" / f"{exe}.log", ready=ready, timeout=timeout
            )
        except launch.LaunchError as err:
            fail(f"{package} {exe} did not start: {err}")
        self.procs[exe] = proc
        return proc

    def sample(self, t: float) -> None:
        self.times.append(t)
        for name, proc in self.procs.items():
            self.samples.setdefault(name, []).append(sample_group(proc.popen.pid))

    def check_alive(self) -> None:
        for name, proc in self.procs.items():
            if not proc.running():
                fail(f"{name} exited with code {proc.popen.returncode} during the soak; its output:\n{proc.tail()}")

    def stop_all(self) -> int:
        """Stop every node and this process's listener; the fingertip poses it counted."""
        for name in ("wearer", "recorder", "policy", "fk_server", "sim"):
            if name in self.procs:
                self.procs.pop(name).stop()
        if self.listener is None:
            return 0
        self.listener.close()
        return self.listener.poses

    def run(self, checkpoint: Path, log: DiagnosticsLog) -> None:
        bags = self.work / "bags"
        self.start("hiro_sim", "sim", ["--ros-args", "-p", "time_mode:=realtime"], r"sim ready")
        self.start(
            "hiro_teach",
            "recorder",
            ["--ros-args", "-p", f"output_dir:={bags}", "-p", "session_name:=soak"],
            r"recorder ready",
        )
        self.start("hiro_kinematics", "fk_server", [], r"fk_server ready")
        # on the simulator's clock, as closed_loop starts it: the camera is stamped in sim time
        self.start(
            "hiro_bc",
            "policy",
            ["--ros-args", "-p", f"checkpoint:={checkpoint}", "-p", "use_sim_time:=true"],
            r"policy ready",
        )
        self.listener = Listener(log)
        deadline = time.monotonic() + 60.0
        while not (log.recorder_reports and log.policy_reports):
            if time.monotonic() > deadline:
                fail("no /diagnostics from the recorder and the policy within 60 s")
            time.sleep(0.2)
        wearer = self.start(
            "hiro_sim",
            "wearer",
            launch.ros_args(
                tasks=wearer_plan(self.minutes), episodes_per_task=1, seed=1, record=True, service_timeout_s=30.0
            ),
            r"\[wearer\] \d+ episodes",
        )
        t0 = time.monotonic()
        end = t0 + self.minutes * 60.0
        next_sample = t0
        while True:
            now = time.monotonic()
            if now >= next_sample:
                self.check_alive()
                self.sample(now - t0)
                next_sample += SAMPLE_PERIOD_S
                print(
                    f"[soak {now - t0:6.0f} s] "
                    + "  ".join(
                        f"{n} {s[-1].rss / 2**20:.0f}MiB/{s[-1].fds}fd/{s[-1].threads}thr/{s[-1].processes}p"
                        for n, s in self.samples.items()
                    )
                    + f"  saved {saved_count(wearer)}",
                    flush=True,
                )
            if next_sample > end + 1e-6:
                break
            time.sleep(max(0.0, min(next_sample, end) - time.monotonic()))
        print(
            f"[soak] {self.minutes:g} min done; stopping the wearer, then the recorder (which "
            f"finalises the open episode)",
            flush=True,
        )
        wearer_code = self.procs.pop("wearer").stop()
        recorder = self.procs.pop("recorder")
        code = recorder.stop()
        if code != 0:
            fail(f"the recorder exited with code {code} when stopped; its output:\n{recorder.tail()}")
        print(
            f"[soak] wearer exited {wearer_code}, recorder exited {code}; "
            f"{saved_count(wearer)} episodes saved by the wearer",
            flush=True,
        )


def wearer_plan(minutes: float) -> list[str]:
    """The paper's five tasks in turn, one episode each, more than ``minutes`` can hold (an
    episode takes 15-25 s): the soak ends the run, not the plan."""
    from hiro_msgs_py.tasks import BC_TASKS

    cycles = int(minutes * 60.0 / (10.0 * len(BC_TASKS))) + 2
    return list(BC_TASKS) * cycles


def saved_count(wearer: launch.Process) -> int:
    """Episodes the wearer reported saved (``... saved <bag> (N messages, M dropped)``)."""
    return wearer.output().count(" saved ")


# -- report ---------------------------------------------------------------------------------------


def report(soak: Soak, log: DiagnosticsLog, bags: list[BagCheck], poses: int, command: str, report_dir: Path) -> bool:
    """Print the table, write the figures; True when every goal is met."""
    rep = BenchReport("soak", command, quick=soak.minutes < 30)
    ok = True
    print(f"\n{'node':<10} {'figure':<8} {'at 1 min':>10} {'end':>10} {'growth':>8}  goal < {GROWTH_GOAL:.0%}")
    for name, samples in soak.samples.items():
        for figure, unit, get, summary in (
            ("rss", "MiB", lambda u: u.rss / 2**20, statistics.median),
            ("fds", "fds", lambda u: float(u.fds), max),
            ("threads", "threads", lambda u: float(u.threads), max),
        ):
            values = [get(u) for u in samples]
            try:
                g = growth(soak.times[: len(values)], values, summary=summary)
            except ValueError as err:
                fail(f"{name} {figure}: {err} (run at least {WARMUP_S / 60 + 1:g} minutes)")
            ok &= (met := g < GROWTH_GOAL)
            at_1 = summary([v for t, v in zip(soak.times, values, strict=False) if t >= WARMUP_S][:WINDOW])
            print(
                f"{name:<10} {figure:<8} {at_1:>10.1f} {summary(values[-WINDOW:]):>10.1f} "
                f"{g:>+8.2%}  {'ok' if met else 'MISSED'}"
            )
            rep.add(
                Figure(
                    f"{name} {figure} growth after minute 1",
                    g,
                    "ratio",
                    goal=f"< {GROWTH_GOAL}",
                    met=met,
                    baseline=f"{figure} at minute 1 ({unit})",
                    baseline_value=at_1,
                    note=f"{summary.__name__} of {WINDOW} samples ({SAMPLE_PERIOD_S:g} s apart) "
                    f"at minute 1 and at the end, whole process group from /proc",
                )
            )
    written = log.per_topic(log.written)
    if sum(written.values()) == 0:
        fail("the recorder's /diagnostics reported no message written")
    dropped, lost = log.per_topic(log.dropped), log.per_topic(log.lost)
    print(f"\n{'topic (recorder /diagnostics)':<32} {'written':>9} {'dropped':>8} {'lost DDS':>9}")
    for topic in sorted(written):
        print(f"{topic:<32} {written[topic]:>9} {dropped.get(topic, 0):>8} {lost.get(topic, 0):>9}")
    bag_dropped, bag_lost = sum(max(b.dropped, 0) for b in bags), sum(max(b.lost, 0) for b in bags)
    missing_counts = sum(1 for b in bags if not b.problem and (b.dropped < 0 or b.lost < 0))
    by_stamps = sum(b.missing for b in bags)
    n_lost = sum(dropped.values()) + sum(lost.values()) + bag_dropped + bag_lost + by_stamps
    ok &= (met := n_lost == 0 and missing_counts == 0)
    print(
        f"bags' metadata: {bag_dropped} dropped, {bag_lost} lost in DDS; missing by header "
        f"stamps ({', '.join(GAP_TOPICS)}): {by_stamps}"
    )
    rep.add(
        Figure(
            "messages dropped or lost (reliable topics)",
            float(n_lost),
            "messages",
            goal="== 0",
            met=met,
            baseline="messages written",
            baseline_value=float(sum(written.values())),
            note=f"recorder /diagnostics per topic per episode: {sum(dropped.values())} dropped, "
            f"{sum(lost.values())} lost in DDS; bags' metadata: {bag_dropped} dropped, "
            f"{bag_lost} lost; {missing_counts} bags without the counts; missing by "
            f"header stamps: {by_stamps}",
        )
    )
    bad = [b for b in bags if b.problem]
    print(
        f"\nepisodes: {len(bags)} bags, {len(bags) - len(bad)} read back whole "
        f"({sum(b.messages for b in bags)} messages deserialised)"
    )
    for b in bad:
        print(f"  UNREADABLE {b.path.name}: {b.problem}")
    if not bags:
        fail("no episode bag was written")
    ok &= not bad
    rep.add(
        Figure(
            "episode bags read back whole",
            float(len(bags) - len(bad)),
            "bags",
            goal=f"== {len(bags)}",
            met=not bad,
            baseline="episode bags written",
            baseline_value=float(len(bags)),
            note="hiro_teach.bag_io: every message deserialised",
        )
    )
    images, steps = int(log.policy.get("images_received", "0")), int(log.policy.get("steps_published", "0"))
    print(
        f"policy: {images} images received, {steps} steps published, latency p99 "
        f"{log.policy.get('latency_p99_ms', '?')} ms; fk_server: {poses} fingertip_poses received"
    )
    if images == 0 or steps == 0 or poses == 0:
        fail(f"a node did no work: policy images_received {images}, steps_published {steps}, fingertip_poses {poses}")
    rep.add(
        Figure(
            "policy images received",
            float(images),
            "images",
            note=f"{steps} steps published; latency p99 {log.policy.get('latency_p99_ms')} ms",
        )
    )
    # no goal: fk_server publishes only joint states inside the limits (check_limits)
    rep.add(
        Figure(
            "fk_server fingertip_poses received by the soak",
            float(poses),
            "messages",
            baseline="joint_states recorded",
            baseline_value=float(written.get("/joint_states", 0)),
        )
    )
    rep.write(report_dir)
    return ok


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--minutes", type=float, default=30.0, help="length of the soak (>= 2)")
    p.add_argument(
        "--out", type=Path, default=ROOT / "output" / "soak", help="work folder: checkpoint, bags, node logs (replaced)"
    )
    p.add_argument("--report-dir", type=Path, default=OUTPUT_DIR, help="where soak.json goes")
    args = p.parse_args(argv)
    if args.minutes < (WARMUP_S + 2 * WINDOW * SAMPLE_PERIOD_S) / 60.0:
        p.error(
            f"--minutes must be >= {(WARMUP_S + 2 * WINDOW * SAMPLE_PERIOD_S) / 60:g} "
            f"(minute 1 plus {2 * WINDOW} samples), got {args.minutes:g}"
        )
    return args


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    work: Path = args.out.resolve()
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    print(f"[soak] {args.minutes:g} min in {work}; ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']}")
    checkpoint = train_checkpoint(work)
    print(f"[soak] checkpoint {checkpoint} (hiro_bc train {' '.join(TRAIN_ARGS)})", flush=True)
    soak, log = Soak(args.minutes, work), DiagnosticsLog()
    try:
        soak.run(checkpoint, log)
    finally:
        poses = soak.stop_all()
    bags = check_session(work / "bags" / "soak")
    ok = report(soak, log, bags, poses, f"python bench/soak.py --minutes {args.minutes:g}", args.report_dir)
    print(f"\n[soak] {'all goals met' if ok else 'GOAL MISSED'}", flush=True)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
