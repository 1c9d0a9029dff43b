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
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from hiro_msgs_py.ros_isolation import isolate

isolate("HIRO_BENCH_DOMAIN_ID")  # loopback discovery, a ROS domain of its own (before any ROS import)

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_report import OUTPUT_DIR, BenchReport, Figure, fail  # noqa: E402

from hiro_msgs_py import launch  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SAMPLE_PERIOD_S = 10.0
WARMUP_S = 60.0
GROWTH_GOAL = 0.05
"""Largest allowed growth of RSS, open fds and threads from minute 1 to the end (fraction)."""
WINDOW = 3
"""Samples whose median is compared at each end of the measured span."""
RECORDER_STATUS = "recorder: recording"
POLICY_STATUS = "policy: behaviour-cloning policy"
TRAIN_ARGS = ["--epochs", "1", "--steps-per-epoch", "3", "--batch-size", "8", "--threads", "1",
              "--no-progress", "--seed", "0"]


# -- /proc sampling (pure stdlib) -------------------------------------------------------------

@dataclass(frozen=True)
class Usage:
    """One sample of a process group: resident memory (bytes), open fds, threads, processes."""

    rss: int
    fds: int
    threads: int
    processes: int


def sample_group(pgid: int) -> Usage:
    """Sum of VmRSS, open fds and threads over the processes of group ``pgid`` (a launched node
    and any interpreter it re-ran), from /proc."""
    rss = fds = threads = n = 0
    for entry in filter(str.isdigit, os.listdir("/proc")):
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
            if int(stat[stat.rindex(")") + 2:].split()[2]) != pgid:  # pgrp, after "pid (comm) "
                continue
            status = Path(f"/proc/{entry}/status").read_text()
            n_fds = len(os.listdir(f"/proc/{entry}/fd"))
        except OSError:  # exited between listing and reading
            continue
        values = dict(line.split(":", 1) for line in status.splitlines() if ":" in line)
        rss += int(values.get("VmRSS", "0 kB").split()[0]) * 1024
        threads += int(values["Threads"])
        fds += n_fds
        n += 1
    return Usage(rss, fds, threads, n)


def growth(times: Sequence[float], values: Sequence[float], start_s: float = WARMUP_S,
           window: int = WINDOW, summary: Callable[[list[float]], float] = statistics.median) -> float:
    """Relative growth of ``values`` from ``start_s`` on: ``summary`` (the median; the max for
    counts that step by one, such as the recorder's open bag file) of the last ``window``
    samples over that of the first ``window`` samples at or after ``start_s``, minus 1.
    ValueError when fewer than ``2 * window`` samples lie at or after ``start_s``."""
    kept = [v for t, v in zip(times, values, strict=True) if t >= start_s]
    if len(kept) < 2 * window:
        raise ValueError(f"{len(kept)} samples from {start_s:.0f} s on; growth needs {2 * window}")
    first, last = summary(kept[:window]), summary(kept[-window:])
    if first <= 0:
        raise ValueError(f"the value at {start_s:.0f} s is {first}: growth is undefined")
    return last / first - 1.0


# -- what the recorder and the policy report on /diagnostics ------------------------------------

@dataclass
class DiagnosticsLog:
    """Per episode and topic, the largest dropped / lost counts the recorder reported (they only
    grow within an episode and restart at 0 with the next), and the policy's counters."""

    recorder_reports: int = 0
    policy_reports: int = 0
    dropped: dict[tuple[str, str], int] = field(default_factory=dict)
    lost: dict[tuple[str, str], int] = field(default_factory=dict)
    written: dict[tuple[str, str], int] = field(default_factory=dict)
    policy: dict[str, str] = field(default_factory=dict)
    lock: threading.Lock = field(default_factory=threading.Lock)

    def note(self, name: str, level: int, values: dict[str, str]) -> None:
        with self.lock:
            if name == RECORDER_STATUS:
                self.recorder_reports += 1
                episode = values.get("episode", "-")
                if episode == "-":
                    return
                for key, value in values.items():
                    kind, _, topic = key.partition(" ")
                    table = {"dropped": self.dropped, "lost_dds": self.lost,
                             "written": self.written}.get(kind)
                    if table is not None and topic:
                        k = (episode, topic)
                        table[k] = max(table.get(k, 0), int(value))
            elif name == POLICY_STATUS:
                self.policy_reports += 1
                self.policy = dict(values)

    def per_topic(self, table: dict[tuple[str, str], int]) -> dict[str, int]:
        with self.lock:
            out: dict[str, int] = {}
            for (_, topic), n in table.items():
                out[topic] = out.get(topic, 0) + n
            return out


class Listener:
    """This process's node: /diagnostics, and a raw count of fk_server's fingertip poses."""

    def __init__(self, log: DiagnosticsLog) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PoseArray
        from hiro_msgs_py.qos import DIAGNOSTICS_QOS, STATE_QOS, to_rclpy
        from rclpy.executors import SingleThreadedExecutor

        from hiro_msgs_py import topics

        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("soak_listener", context=self.context)
        self.poses = 0
        self.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._on_diag,
                                      to_rclpy(DIAGNOSTICS_QOS))
        self.node.create_subscription(PoseArray, topics.FINGERTIP_POSES, self._on_poses,
                                      to_rclpy(STATE_QOS), raw=True)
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
            self.log.note(status.name, status.level[0] if isinstance(status.level, bytes)
                          else int(status.level), {kv.key: kv.value for kv in status.values})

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
    cmd = [str(launch.executable_path("hiro_bc", "train")), "--data", str(data), "--out", str(run),
           "--cache-dir", str(work / "cache"), *TRAIN_ARGS]
    done = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                          stdin=subprocess.DEVNULL, timeout=900, start_new_session=True)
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

    def start(self, package: str, exe: str, args: Sequence[str], ready: str | None,
              timeout: float = 120.0) -> launch.Process:
        try:
            proc = launch.start(package, exe, args, log_path=self.work / "logs" / f"{exe}.log",
                                ready=ready, timeout=timeout)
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
                fail(f"{name} exited with code {proc.popen.returncode} during the soak; its "
                     f"output:\n{proc.tail()}")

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
        self.start("hiro_teach", "recorder", ["--ros-args", "-p", f"output_dir:={bags}",
                                              "-p", "session_name:=soak"], r"recorder ready")
        self.start("hiro_kinematics", "fk_server", [], r"fk_server ready")
        # on the simulator's clock, as closed_loop starts it: the camera is stamped in sim time
        self.start("hiro_bc", "policy", ["--ros-args", "-p", f"checkpoint:={checkpoint}",
                                         "-p", "use_sim_time:=true"], r"policy ready")
        self.listener = Listener(log)
        deadline = time.monotonic() + 60.0
        while not (log.recorder_reports and log.policy_reports):
            if time.monotonic() > deadline:
                fail("no /diagnostics from the recorder and the policy within 60 s")
            time.sleep(0.2)
        wearer = self.start("hiro_sim", "wearer", [
            "--ros-args", "-p", f"tasks:=[{','.join(wearer_plan(self.minutes))}]",
            "-p", "episodes_per_task:=1", "-p", "seed:=1", "-p", "record:=true",
            "-p", "service_timeout_s:=30.0"], r"\[wearer\] \d+ episodes")
        t0 = time.monotonic()
        end = t0 + self.minutes * 60.0
        next_sample = t0
        while True:
            now = time.monotonic()
            if now >= next_sample:
                self.check_alive()
                self.sample(now - t0)
                next_sample += SAMPLE_PERIOD_S
                print(f"[soak {now - t0:6.0f} s] " + "  ".join(
                    f"{n} {s[-1].rss / 2**20:.0f}MiB/{s[-1].fds}fd/{s[-1].threads}thr/{s[-1].processes}p"
                    for n, s in self.samples.items()) + f"  saved {saved_count(wearer)}",
                    flush=True)
            if next_sample > end + 1e-6:
                break
            time.sleep(max(0.0, min(next_sample, end) - time.monotonic()))
        print(f"[soak] {self.minutes:g} min done; stopping the wearer, then the recorder (which "
              f"finalises the open episode)", flush=True)
        wearer_code = self.procs.pop("wearer").stop()
        recorder = self.procs.pop("recorder")
        code = recorder.stop()
        if code != 0:
            fail(f"the recorder exited with code {code} when stopped; its output:\n{recorder.tail()}")
        print(f"[soak] wearer exited {wearer_code}, recorder exited {code}; "
              f"{saved_count(wearer)} episodes saved by the wearer", flush=True)


def wearer_plan(minutes: float) -> list[str]:
    """The paper's five tasks in turn, one episode each, more than ``minutes`` can hold (an
    episode takes 15-25 s): the soak ends the run, not the plan."""
    from hiro_msgs_py.tasks import BC_TASKS

    cycles = int(minutes * 60.0 / (10.0 * len(BC_TASKS))) + 2
    return list(BC_TASKS) * cycles


def saved_count(wearer: launch.Process) -> int:
    """Episodes the wearer reported saved (``... saved <bag> (N messages, M dropped)``)."""
    return wearer.output().count(" saved ")


# -- episodes read back -------------------------------------------------------------------------

GAP_TOPICS = {"/joint_states": "publish_rate_hz", "/camera/image_raw": "camera_rate_hz",
              "/rail/state": "aux_rate_hz"}
"""Topics the simulator stamps at a fixed rate of simulated time (its YAML's parameter)."""


def nominal_periods_ns() -> dict[str, float]:
    """The period of each GAP_TOPICS topic from the simulator's installed ``config/sim.yaml``."""
    import yaml
    from ament_index_python.packages import get_package_share_directory

    path = Path(get_package_share_directory("hiro_sim")) / "config" / "sim.yaml"
    params = yaml.safe_load(path.read_text())["sim"]["ros__parameters"]
    return {topic: 1e9 / float(params[key]) for topic, key in GAP_TOPICS.items()}


def missing_by_stamps(stamps_ns: Sequence[int], period_ns: float) -> int:
    """Messages missing from a stream stamped every ``period_ns``: each interval longer than
    1.5 periods counts its whole periods less one (the simulator's stamps jitter by a physics
    step, 2 ms, well under half of any period checked)."""
    missing = 0
    for a, b in zip(stamps_ns, stamps_ns[1:], strict=False):
        if b - a > 1.5 * period_ns:
            missing += round((b - a) / period_ns) - 1
    return missing


@dataclass(frozen=True)
class BagCheck:
    """One episode bag read back: messages deserialised against the metadata's count, the
    recorder's own dropped / lost counts of the episode, messages missing by their header
    stamps (GAP_TOPICS, independent of the recorder's counts); ``problem``: "" = read whole."""

    path: Path
    messages: int
    expected: int
    dropped: int
    lost: int
    missing: int
    problem: str


def check_bag(path: Path, periods_ns: dict[str, float]) -> BagCheck:
    from hiro_teach.errors import BagError

    from hiro_teach import bag_io

    try:
        with bag_io.open_episode(path) as episode:
            n = sum(1 for msg in episode.messages() if msg.msg is not None)
            missing = sum(missing_by_stamps(episode.header_stamps(t).tolist(), period)
                          for t, period in periods_ns.items() if episode.resolve_topic(t))
            custom = episode.custom_data
            problem = "" if n == episode.message_count else (
                f"{n} messages read, metadata says {episode.message_count}")
            return BagCheck(path, n, episode.message_count, int(custom.get("hiro.dropped_count", -1)),
                            int(custom.get("hiro.dds_lost_count", -1)), missing, problem)
    except BagError as err:
        return BagCheck(path, 0, 0, 0, 0, 0, str(err))


def check_session(session: Path) -> list[BagCheck]:
    from hiro_teach import bag_io

    periods = nominal_periods_ns()
    return [check_bag(p, periods) for p in bag_io.list_episodes(session)] if session.is_dir() else []


# -- report ---------------------------------------------------------------------------------------

def report(soak: Soak, log: DiagnosticsLog, bags: list[BagCheck], poses: int,
           command: str, report_dir: Path) -> bool:
    """Print the table, write the figures; True when every goal is met."""
    rep = BenchReport("soak", command, quick=soak.minutes < 30)
    ok = True
    print(f"\n{'node':<10} {'figure':<8} {'at 1 min':>10} {'end':>10} {'growth':>8}  goal < "
          f"{GROWTH_GOAL:.0%}")
    for name, samples in soak.samples.items():
        for figure, unit, get, summary in (
                ("rss", "MiB", lambda u: u.rss / 2**20, statistics.median),
                ("fds", "fds", lambda u: float(u.fds), max),
                ("threads", "threads", lambda u: float(u.threads), max)):
            values = [get(u) for u in samples]
            try:
                g = growth(soak.times[:len(values)], values, summary=summary)
            except ValueError as err:
                fail(f"{name} {figure}: {err} (run at least {WARMUP_S / 60 + 1:g} minutes)")
            ok &= (met := g < GROWTH_GOAL)
            at_1 = summary([v for t, v in zip(soak.times, values, strict=False) if t >= WARMUP_S][:WINDOW])
            print(f"{name:<10} {figure:<8} {at_1:>10.1f} {summary(values[-WINDOW:]):>10.1f} "
                  f"{g:>+8.2%}  {'ok' if met else 'MISSED'}")
            rep.add(Figure(f"{name} {figure} growth after minute 1", g, "ratio",
                           goal=f"< {GROWTH_GOAL}", met=met, baseline=f"{figure} at minute 1 ({unit})",
                           baseline_value=at_1,
                           note=f"{summary.__name__} of {WINDOW} samples ({SAMPLE_PERIOD_S:g} s apart) "
                                f"at minute 1 and at the end, whole process group from /proc"))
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
    print(f"bags' metadata: {bag_dropped} dropped, {bag_lost} lost in DDS; missing by header "
          f"stamps ({', '.join(GAP_TOPICS)}): {by_stamps}")
    rep.add(Figure("messages dropped or lost (reliable topics)", float(n_lost), "messages",
                   goal="== 0", met=met, baseline="messages written", baseline_value=float(sum(written.values())),
                   note=f"recorder /diagnostics per topic per episode: {sum(dropped.values())} dropped, "
                        f"{sum(lost.values())} lost in DDS; bags' metadata: {bag_dropped} dropped, "
                        f"{bag_lost} lost; {missing_counts} bags without the counts; missing by "
                        f"header stamps: {by_stamps}"))
    bad = [b for b in bags if b.problem]
    print(f"\nepisodes: {len(bags)} bags, {len(bags) - len(bad)} read back whole "
          f"({sum(b.messages for b in bags)} messages deserialised)")
    for b in bad:
        print(f"  UNREADABLE {b.path.name}: {b.problem}")
    if not bags:
        fail("no episode bag was written")
    ok &= not bad
    rep.add(Figure("episode bags read back whole", float(len(bags) - len(bad)), "bags",
                   goal=f"== {len(bags)}", met=not bad, baseline="episode bags written",
                   baseline_value=float(len(bags)), note="hiro_teach.bag_io: every message deserialised"))
    images, steps = int(log.policy.get("images_received", "0")), int(log.policy.get("steps_published", "0"))
    print(f"policy: {images} images received, {steps} steps published, latency p99 "
          f"{log.policy.get('latency_p99_ms', '?')} ms; fk_server: {poses} fingertip_poses received")
    if images == 0 or steps == 0 or poses == 0:
        fail(f"a node did no work: policy images_received {images}, steps_published {steps}, "
             f"fingertip_poses {poses}")
    rep.add(Figure("policy images received", float(images), "images",
                   note=f"{steps} steps published; latency p99 {log.policy.get('latency_p99_ms')} ms"))
    # no goal: fk_server publishes only joint states inside the limits (check_limits)
    rep.add(Figure("fk_server fingertip_poses received by the soak", float(poses), "messages",
                   baseline="joint_states recorded", baseline_value=float(written.get("/joint_states", 0))))
    rep.write(report_dir)
    return ok


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--minutes", type=float, default=30.0, help="length of the soak (>= 2)")
    p.add_argument("--out", type=Path, default=ROOT / "output" / "soak",
                   help="work folder: checkpoint, bags, node logs (replaced)")
    p.add_argument("--report-dir", type=Path, default=OUTPUT_DIR, help="where soak.json goes")
    args = p.parse_args(argv)
    if args.minutes < (WARMUP_S + 2 * WINDOW * SAMPLE_PERIOD_S) / 60.0:
        p.error(f"--minutes must be >= {(WARMUP_S + 2 * WINDOW * SAMPLE_PERIOD_S) / 60:g} "
                f"(minute 1 plus {2 * WINDOW} samples), got {args.minutes:g}")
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
    ok = report(soak, log, bags, poses, f"python bench/soak.py --minutes {args.minutes:g}",
                args.report_dir)
    print(f"\n[soak] {'all goals met' if ok else 'GOAL MISSED'}", flush=True)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
