"""Benchmark of hiro_teach's recorder (run: ``source env.sh && python bench/bench_teach.py``).

1. Write throughput for the demo message mix (30 Hz 160x320 rgb8 images + camera_info,
   200 Hz joint states, 100 Hz joint commands, 15 Hz joint steps, 50 Hz rail state, 1 Hz
   diagnostics): the recorder's write path (bounded queue -> writer thread -> rosbags MCAP,
   flushed + fsync'd every 0.5 s) against a bare ``rosbags`` Writer on the same messages,
   same run, interleaved rounds.  The headline ratio compares the writes alone (first message
   to last written), which does not depend on the episode's length; the per-episode fixed cost
   (recorder start+stop vs bare open+close) and the whole-episode ratio are printed beside it.
   Goal: ratio >= 0.5.
2. A live recording over DDS: the installed recorder node (a separate process) records a
   publisher process that sends the demo mix at its real rates with the HIRO QoS
   (``hiro_msgs_py.qos``: STATE_QOS / COMMAND_QOS, the camera best-effort IMAGE_QOS or, with
   ``--camera-reliable``, CAMERA_PUBLISHER_QOS); the publisher is up before the episode starts
   (as the driver is) and waits until every reliable sample is acknowledged.  Published
   against recorded per topic, with what DDS reported lost to the recorder (message_lost
   events) and the recorder's longest scheduling stall; the recorder's CPU use against a bare
   raw subscriber of the same topics running alongside (same run); the load average.

Loss injection (to find where messages are lost): ``--stall S E`` SIGSTOPs the recorder for S
seconds every E seconds; ``--recorder-cpu-quota F`` caps it at F of a core (cgroup v1, root).

``--quick``: a 10 s live recording instead of 60 s (the throughput part, 20 s of messages in 5
rounds, takes a few seconds either way).  ``--live-seconds 600``
gives the issue's 10-minute figure.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench_report import BenchReport, Figure

from hiro_msgs_py.ros_isolation import isolate

isolate("HIRO_BENCH_DOMAIN_ID")  # loopback discovery, a ROS domain of its own (before any ROS import)

import yaml  # noqa: E402
from bench_report import fail  # noqa: E402
from loss_injection import Staller, cgroup_throttled, limit_cpu, release_cgroup  # noqa: E402
from proc_sampling import group_cpu_s  # noqa: E402
from teach_mix import RATES, is_bench_diagnostics, make_msg  # noqa: E402
from teach_throughput import throughput  # noqa: E402

from hiro_msgs_py.launch import stop_process  # noqa: E402
from hiro_msgs_py.node_utils import spin_call, spin_until  # noqa: E402

MATCH_TIMEOUT_S = 60.0
"""Wall seconds for discovery, matching and a service answer before the bench fails."""

# ---------------------------------------------------------------------------------------------
# 1. Throughput: teach_throughput.py.
# 2. Live: publisher and bare-subscriber processes (this script in another mode).


def _publisher_qos() -> dict:
    from hiro_msgs_py import qos as Q

    return {
        "/camera/image_raw": Q.IMAGE_QOS,
        "/camera/camera_info": Q.IMAGE_QOS,
        "/joint_command": Q.COMMAND_QOS,
        "/joint_step": Q.COMMAND_QOS,
        "/diagnostics": Q.DIAGNOSTICS_QOS,
    }


def run_publisher(seconds: float, depth: int, go_file: str, camera_reliable: bool = False) -> None:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from hiro_msgs_py import qos as Q
    from hiro_teach.recorder_node import message_class

    rclpy.init()
    node = rclpy.create_node("bench_publisher")
    pubs, counts = {}, {t: 0 for t in RATES}
    PUBLISHER_QOS = _publisher_qos()  # noqa: N806 - what the HIRO nodes offer per topic
    for topic, (ty, _) in RATES.items():
        camera = topic.startswith("/camera")
        spec = PUBLISHER_QOS.get(topic, Q.STATE_QOS)
        if camera and camera_reliable:  # --camera-reliable: a reliable camera publisher
            spec = Q.CAMERA_PUBLISHER_QOS
        profile = Q.to_rclpy(spec)
        if depth > 0 and not camera:  # --publisher-depth: a deeper writer history
            profile.depth = depth
        pubs[topic] = node.create_publisher(message_class(ty), topic, profile)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    try:  # the recorder and the bare counter subscribe every topic
        spin_until(
            ex,
            lambda: all(p.get_subscription_count() >= 2 for p in pubs.values()),
            MATCH_TIMEOUT_S,
            "every topic matched by the recorder and the counter",
        )
    except TimeoutError as err:
        counts_now = {t: p.get_subscription_count() for t, p in pubs.items()}
        print(
            f"publisher: {err}; subscribers per topic {counts_now} (ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID')})",
            flush=True,
        )
        raise SystemExit(1) from None
    print("MATCHED", flush=True)
    go = Path(go_file)  # the bench starts the episode, then creates go_file
    try:
        spin_until(ex, go.exists, MATCH_TIMEOUT_S, f"the bench's go file {go}")
    except TimeoutError as err:
        print(f"publisher: {err}", flush=True)
        raise SystemExit(1) from None
    time.sleep(0.5)
    print("PUBLISHING", flush=True)
    msgs = {t: [make_msg(t, i, 0) for i in range(4)] for t in RATES}
    next_t = {t: time.monotonic() for t in RATES}
    end = time.monotonic() + seconds
    while True:
        now = time.monotonic()
        if now >= end:
            break
        topic = min(next_t, key=lambda name: next_t[name])
        if next_t[topic] > now:
            time.sleep(next_t[topic] - now)
        msg = msgs[topic][counts[topic] % 4]
        msg.header.stamp = node.get_clock().now().to_msg()
        pubs[topic].publish(msg)
        counts[topic] += 1
        next_t[topic] += 1.0 / RATES[topic][1]
    # Stay until every subscriber acknowledged every reliable sample (a stalled recorder asks
    # for resends after the next heartbeat): leaving earlier would lose them in the bench.
    from rclpy.duration import Duration

    acked = all(
        p.wait_for_all_acked(Duration(seconds=10))
        for t, p in pubs.items()
        if PUBLISHER_QOS.get(t, Q.STATE_QOS).reliability == "reliable" or (camera_reliable and t.startswith("/camera"))
    )
    time.sleep(1.0)
    print("COUNTS " + json.dumps({**counts, "_acked": acked}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


def run_counter() -> None:
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from hiro_teach.recorder_node import message_class

    rclpy.init()
    node = rclpy.create_node("bench_counter")
    counts = {t: 0 for t in RATES}

    def make_cb(topic: str):  # noqa: ANN202
        def cb(data: bytes) -> None:
            if topic != "/diagnostics" or is_bench_diagnostics(data):
                counts[topic] += 1

        return cb

    for topic, (ty, _) in RATES.items():
        rel = ReliabilityPolicy.BEST_EFFORT if topic.startswith("/camera") else ReliabilityPolicy.RELIABLE
        node.create_subscription(
            message_class(ty), topic, make_cb(topic), QoSProfile(depth=100, reliability=rel), raw=True
        )
    print("COUNTER READY", flush=True)
    signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt()))
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    print("COUNTS " + json.dumps(counts), flush=True)


def spawn(argv: list[str], log: Path) -> subprocess.Popen:
    return subprocess.Popen(
        argv,
        stdout=log.open("wb"),
        stderr=subprocess.STDOUT,
        start_new_session=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )


def wait_text(log: Path, text: str, proc: subprocess.Popen, timeout: float) -> str:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        out = log.read_text(errors="replace")
        if text in out:
            return out
        if proc.poll() is not None:
            break
        time.sleep(0.1)
    raise RuntimeError(f"{log.name}: no {text!r}; output:\n{log.read_text(errors='replace')[-3000:]}")


def stop(proc: subprocess.Popen) -> None:
    stop_process(proc, timeout=20.0)


def check_possible(published: dict, recorded: dict, counted: dict) -> None:
    """Exit non-zero (``bench_report.fail``) when a loss figure cannot be measured: a topic
    that nothing published, or that neither the recorder nor the bare counter received (the
    processes were not on one ROS domain, say): "lost 100 %" would measure the bench."""
    silent = [t for t in RATES if published.get(t, 0) == 0]
    if silent:
        fail(f"the publisher sent nothing on {silent}")
    unseen = [t for t in RATES if recorded.get(t, 0) == 0 and counted.get(t, 0) == 0]
    if unseen:
        fail(
            f"neither the recorder nor the bare subscriber received {unseen} "
            f"(published {published}): the live figures would measure the bench, not the recorder"
        )


def live(
    root: Path,
    seconds: float,
    depth: int,
    cpu_quota: float = 0.0,
    quota_period_ms: int = 100,
    camera_reliable: bool = False,
    stall: tuple[float, float] = (0.0, 0.0),
) -> dict:
    import rclpy
    from ament_index_python.packages import get_package_prefix
    from rclpy.executors import SingleThreadedExecutor

    from hiro_interfaces.srv import StartEpisode, StopEpisode
    from hiro_msgs_py import topics as T
    from hiro_teach import bag_io

    exe = Path(get_package_prefix("hiro_teach")) / "lib" / "hiro_teach" / "recorder"
    rec_log, cnt_log, pub_log = root / "recorder.log", root / "counter.log", root / "pub.log"
    recorder = spawn([str(exe), "--ros-args", "-p", f"output_dir:={root}", "-p", "session_name:=live"], rec_log)
    counter = spawn([sys.executable, __file__, "--counter"], cnt_log)
    procs = [recorder, counter]
    group = None
    rclpy.init()
    node = rclpy.create_node("bench_control")
    ex = SingleThreadedExecutor()
    ex.add_node(node)

    def call(cli, req):  # noqa: ANN001, ANN202
        # sent once: a re-sent start_episode would be refused as "already recording"
        return spin_call(ex, cli, req, MATCH_TIMEOUT_S, idempotent=False)

    try:
        wait_text(rec_log, "recorder ready", recorder, 30)
        wait_text(cnt_log, "COUNTER READY", counter, 30)
        if cpu_quota > 0:
            group = limit_cpu(recorder.pid, cpu_quota, quota_period_ms)
        # The publisher is up before the episode starts (as the driver is when teaching), so
        # the recorder has adapted its subscriptions and records the offered QoS.
        go = root / "go"
        publisher = spawn(
            [
                sys.executable,
                __file__,
                "--publisher",
                str(seconds),
                "--publisher-depth",
                str(depth),
                "--go-file",
                str(go),
            ]
            + (["--camera-reliable"] if camera_reliable else []),
            pub_log,
        )
        procs.append(publisher)
        wait_text(pub_log, "MATCHED", publisher, MATCH_TIMEOUT_S + 30)
        time.sleep(2.5)  # the recorder re-checks its publishers' QoS every second
        start = call(node.create_client(StartEpisode, T.START_EPISODE), StartEpisode.Request(task="bench"))
        if not start.success:
            fail(f"the recorder refused to start an episode: {start.message}")
        go.touch()
        wait_text(pub_log, "PUBLISHING", publisher, 60)
        cpu0 = (group_cpu_s(recorder.pid), group_cpu_s(counter.pid), time.monotonic())
        staller = Staller(recorder.pid, *stall) if stall[0] > 0 else None
        try:
            out = wait_text(pub_log, "COUNTS", publisher, seconds + 60)
        finally:
            if staller is not None:
                staller.close()
        time.sleep(2.0)  # let a stalled recorder take what DDS still holds for it
        cpu1 = (group_cpu_s(recorder.pid), group_cpu_s(counter.pid), time.monotonic())
        published = json.loads(out.split("COUNTS ", 1)[1].splitlines()[0])
        acked = published.pop("_acked")
        res = call(node.create_client(StopEpisode, T.STOP_EPISODE), StopEpisode.Request(success_label=True))
        stop(counter)
        counted = json.loads(cnt_log.read_text().split("COUNTS ", 1)[1].splitlines()[0])
        with bag_io.open_episode(res.bag_path) as ep:
            recorded = {t: info.count if (info := ep.topic_info(t)) else 0 for t in RATES}
            # /diagnostics also holds the recorder's own status: count the publisher's only
            recorded["/diagnostics"] = sum(is_bench_diagnostics(m.raw) for m in ep.messages(["/diagnostics"], raw=True))
        check_possible(published, recorded, counted)
        session = yaml.safe_load((root / "live" / "session.yaml").read_text())
        entry = session["episodes"][-1]
        wall = cpu1[2] - cpu0[2]
        return {
            "published": published,
            "recorded": recorded,
            "counted": counted,
            "dropped": int(res.dropped_count),
            "dds_lost": entry.get("dds_lost") or {},
            "max_wakeup_delay_s": entry.get("max_wakeup_delay_s"),
            "acked": acked,
            "recorder_cpu": (cpu1[0] - cpu0[0]) / wall,
            "counter_cpu": (cpu1[1] - cpu0[1]) / wall,
            "wall_s": wall,
            "throttled": cgroup_throttled(group),
            "stalls": staller.count if staller is not None else 0,
        }
    finally:
        release_cgroup(group)
        for proc in procs:
            stop(proc)
        node.destroy_node()
        rclpy.try_shutdown()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--seconds", type=float, default=None, help="seconds of demo mix written")
    parser.add_argument("--live-seconds", type=float, default=None)
    parser.add_argument("--publisher", type=float, default=None, help=argparse.SUPPRESS)
    parser.add_argument("--counter", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--go-file", default="", help=argparse.SUPPRESS)
    parser.add_argument(
        "--publisher-depth",
        type=int,
        default=0,
        help="history depth of the test publishers (0 = the HIRO QoS: "
        "hiro_msgs_py.qos STATE_QOS/COMMAND_QOS, IMAGE_QOS for the camera)",
    )
    parser.add_argument(
        "--recorder-cpu-quota",
        type=float,
        default=0.0,
        help="starve the recorder: limit it to this fraction of one core "
        "(cgroup v1 cpu quota, needs root; 0 = no limit)",
    )
    parser.add_argument(
        "--quota-period-ms",
        type=int,
        default=100,
        help="cgroup period: a throttled recorder stops for up to (1 - quota) x this",
    )
    parser.add_argument(
        "--camera-reliable",
        action="store_true",
        help="the test camera publishes reliable (hiro_msgs_py.qos "
        "CAMERA_PUBLISHER_QOS) instead of the best-effort IMAGE_QOS",
    )
    parser.add_argument(
        "--stall",
        type=float,
        nargs=2,
        default=(0.0, 0.0),
        metavar=("STALL_S", "EVERY_S"),
        help="SIGSTOP the recorder for STALL_S every EVERY_S during the live run",
    )
    parser.add_argument("--skip-throughput", action="store_true", help="only the live recording")
    parser.add_argument("--skip-live", action="store_true", help="only the write throughput")
    args = parser.parse_args()
    if args.publisher is not None:
        run_publisher(args.publisher, args.publisher_depth, args.go_file, args.camera_reliable)
        return 0
    if args.counter:
        run_counter()
        return 0
    # The throughput part takes a few seconds in either mode: a shorter mix (~0.1 s of writing
    # per timing) would time scheduler noise and per-episode fixed costs, so --quick shortens
    # only the live recording.
    seconds = args.seconds or 20.0
    live_seconds = args.live_seconds or (10.0 if args.quick else 60.0)
    root = Path(tempfile.mkdtemp(prefix="bench_teach_"))
    report = BenchReport("bench_teach", " ".join(["python bench/bench_teach.py", *sys.argv[1:]]), quick=args.quick)
    try:
        if not args.skip_throughput:
            report.add(throughput(root, seconds, 5))
        if args.skip_live:
            report.write()
            return 0
        print(f"live recording over DDS, {live_seconds:.0f} s ...", flush=True)
        load0 = os.getloadavg()
        res = live(
            root,
            live_seconds,
            args.publisher_depth,
            args.recorder_cpu_quota,
            args.quota_period_ms,
            args.camera_reliable,
            tuple(args.stall),
        )
        load1 = os.getloadavg()
        lost_total = 0
        for topic in RATES:
            pub, rec, cnt = res["published"][topic], res["recorded"][topic], res["counted"][topic]
            lost_total += pub - rec
            print(
                f"  {topic:<22} published {pub:>7}  recorded {rec:>7}  lost {pub - rec:>5}  "
                f"(DDS reported lost {res['dds_lost'].get(topic, 0)}; bare subscriber got {cnt})"
            )
        print(
            f"  recorder dropped (queue full): {res['dropped']}; lost in total: {lost_total}; "
            f"publishers saw every reliable sample acknowledged: {res['acked']}"
        )
        if res["throttled"]:
            print(
                f"  recorder CPU quota {args.recorder_cpu_quota:g} core per "
                f"{args.quota_period_ms} ms: {res['throttled']}"
            )
        print(f"  recorder's longest scheduling stall (writer thread woke late): {res['max_wakeup_delay_s']} s")
        if res["stalls"]:
            print(
                f"  recorder stopped (SIGSTOP) {res['stalls']} times for {args.stall[0]:g} s every {args.stall[1]:g} s"
            )
        print(f"  load average before {load0[0]:.2f}, after {load1[0]:.2f} (1 min), {load1[1]:.2f} (5 min)")
        print(
            f"  recorder CPU {res['recorder_cpu'] * 100:.1f} % of a core; bare raw subscriber "
            f"{res['counter_cpu'] * 100:.1f} %; ratio {res['recorder_cpu'] / max(res['counter_cpu'], 1e-9):.2f}"
        )
        # A best-effort camera (the default test camera) may lose frames in DDS, counted; the
        # reliable topics must lose nothing.
        reliable = [t for t in RATES if args.camera_reliable or not t.startswith("/camera/")]
        lost_reliable = sum(res["published"][t] - res["recorded"][t] for t in reliable)
        report.add(
            Figure(
                f"messages lost on reliable topics, live recording over DDS ({live_seconds:.0f} s)",
                float(lost_reliable),
                "messages",
                "== 0",
                lost_reliable == 0,
                "messages published on those topics",
                float(sum(res["published"][t] for t in reliable)),
                f"lost in total {lost_total} (best-effort camera included); queue drops "
                f"{res['dropped']}; DDS reported {sum(res['dds_lost'].values())}",
            )
        )
        report.add(
            Figure(
                "recorder CPU / bare raw subscriber of the same topics",
                float(res["recorder_cpu"] / max(res["counter_cpu"], 1e-9)),
                "ratio",
                baseline="bare raw subscriber (% of a core)",
                baseline_value=float(res["counter_cpu"] * 100),
                note=f"recorder {res['recorder_cpu'] * 100:.1f} % of a core",
            )
        )
    finally:
        shutil.rmtree(root, ignore_errors=True)
    report.write()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
