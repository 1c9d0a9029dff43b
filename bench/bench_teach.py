"""Benchmark of hiro_teach's recorder (run: ``source env.sh && python bench/bench_teach.py``).

1. Write throughput for the demo message mix (30 Hz 160x320 rgb8 images + camera_info,
   200 Hz joint states, 100 Hz joint commands, 15 Hz joint steps, 50 Hz rail state, 1 Hz
   diagnostics): the recorder's write path (bounded queue -> writer thread -> rosbags MCAP,
   flushed + fsync'd every 0.5 s) against a bare ``rosbags`` Writer on the same messages,
   same run.  Goal: ratio >= 0.5.
2. A live recording over DDS: the installed recorder node (a separate process) records a
   publisher process that sends the demo mix at its real rates (images with the simulator's
   best-effort IMAGE_QOS); published against recorded per topic; the recorder's CPU use
   against a bare raw subscriber of the same topics running alongside (same run).

``--quick``: 4 s of messages and a 10 s live recording.  ``--live-seconds 600`` gives the
issue's 10-minute figure.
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

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(150 + os.getpid() % 60))

import numpy as np  # noqa: E402

RATES = {  # topic -> (type, Hz)
    "/camera/image_raw": ("sensor_msgs/msg/Image", 30.0),
    "/camera/camera_info": ("sensor_msgs/msg/CameraInfo", 30.0),
    "/joint_states": ("sensor_msgs/msg/JointState", 200.0),
    "/joint_command": ("sensor_msgs/msg/JointState", 100.0),
    "/joint_step": ("hiro_interfaces/msg/JointStep", 15.0),
    "/rail/state": ("sensor_msgs/msg/JointState", 50.0),
    "/diagnostics": ("diagnostic_msgs/msg/DiagnosticArray", 1.0),
}


# ---------------------------------------------------------------------------------------------
# Message mix (rclpy messages; CDR bytes via rclpy.serialization).

def make_msg(topic: str, i: int, stamp_ns: int):  # noqa: ANN201
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from hiro_msgs_py.conversions import array_to_image, array_to_joint_step, arrays_to_joint_state, ns_to_stamp
    from sensor_msgs.msg import CameraInfo

    if topic == "/camera/image_raw":
        return array_to_image(_FRAMES[i % len(_FRAMES)], stamp_ns=stamp_ns)
    if topic == "/camera/camera_info":
        msg = CameraInfo(height=160, width=320)
        msg.header.stamp = ns_to_stamp(stamp_ns)
        return msg
    if topic in ("/joint_states", "/joint_command"):
        q = np.sin(np.arange(15) + i * 0.01)
        return arrays_to_joint_state(q, q * 0.1, q * 0.01, stamp_ns=stamp_ns)
    if topic == "/joint_step":
        return array_to_joint_step((np.arange(15) + i) % 3 == 0, stamp_ns=stamp_ns)
    if topic == "/rail/state":
        from sensor_msgs.msg import JointState

        msg = JointState(name=["rail"], position=[0.1 * i % 1.0])
        msg.header.stamp = ns_to_stamp(stamp_ns)
        return msg
    msg = DiagnosticArray(status=[DiagnosticStatus(name="hiro", message="ok")])
    msg.header.stamp = ns_to_stamp(stamp_ns)
    return msg


_FRAMES = [np.random.default_rng(k).integers(0, 255, (160, 320, 3), dtype=np.uint8)
           for k in range(4)]


def demo_mix(seconds: float) -> list[tuple[str, int, bytes]]:
    """(topic, log_time_ns, CDR) in time order for ``seconds`` of the demo mix."""
    from rclpy.serialization import serialize_message

    t0 = time.time_ns()
    items = []
    for topic, (_, hz) in RATES.items():
        n = max(1, int(seconds * hz))
        cache: dict[int, bytes] = {}
        for i in range(n):
            t = t0 + int(i * 1e9 / hz)
            key = i % 4 if topic == "/camera/image_raw" else i % 50
            if key not in cache:
                cache[key] = serialize_message(make_msg(topic, i, t))
            items.append((topic, t, cache[key]))
    items.sort(key=lambda x: x[1])
    return items


# ---------------------------------------------------------------------------------------------
# 1. Throughput.

def bare_writer(path: Path, items) -> float:  # noqa: ANN001
    from hiro_teach.bag_io import make_typestore
    from rosbags.rosbag2 import StoragePlugin, Writer

    store = make_typestore()
    start = time.perf_counter()
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {t: w.add_connection(t, ty, typestore=store) for t, (ty, _) in RATES.items()}
        for topic, t, data in items:
            w.write(conns[topic], t, data)
    return time.perf_counter() - start


def recorder_path(root: Path, items) -> tuple[float, int]:  # noqa: ANN001
    from hiro_teach.episode_writer import TopicSpec
    from hiro_teach.recorder import Recorder, RecorderConfig

    rec = Recorder(RecorderConfig(output_dir=str(root), session_name="bench", flush_period_s=0.5,
                                  fsync=True, queue_size=2000))
    specs = [TopicSpec(t, ty) for t, (ty, _) in RATES.items()]
    start = time.perf_counter()
    rec.start_episode(specs, task="bench")
    for topic, t, data in items:
        while rec.queue_fill > 0.9:  # producer faster than the disk: wait, never drop
            time.sleep(0.005)
        rec.offer(topic, t, data)
    result = rec.stop_episode(success=True)
    elapsed = time.perf_counter() - start
    rec.close()
    assert result.message_count == len(items), result
    return elapsed, result.dropped_count


# ---------------------------------------------------------------------------------------------
# 2. Live: publisher and bare-subscriber processes (this script in another mode).

def run_publisher(seconds: float, depth: int) -> None:
    import rclpy
    from hiro_teach.recorder_node import message_class
    from rclpy.executors import SingleThreadedExecutor

    from hiro_msgs_py import qos as Q

    rclpy.init()
    node = rclpy.create_node("bench_publisher")
    pubs, counts = {}, {t: 0 for t in RATES}
    for topic, (ty, _) in RATES.items():
        spec = Q.IMAGE_QOS if topic.startswith("/camera") else Q.STATE_QOS
        profile = Q.to_rclpy(spec)
        if depth > 0:  # --publisher-depth: what a deeper writer history would change
            profile.depth = depth
        pubs[topic] = node.create_publisher(message_class(ty), topic, profile)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and not all(
            p.get_subscription_count() >= 2 for p in pubs.values()):
        ex.spin_once(timeout_sec=0.05)
    time.sleep(1.0)
    print("PUBLISHING", flush=True)
    msgs = {t: [make_msg(t, i, 0) for i in range(4)] for t in RATES}
    next_t = {t: time.monotonic() for t in RATES}
    end = time.monotonic() + seconds
    while True:
        now = time.monotonic()
        if now >= end:
            break
        topic = min(next_t, key=next_t.get)
        if next_t[topic] > now:
            time.sleep(next_t[topic] - now)
        msg = msgs[topic][counts[topic] % 4]
        msg.header.stamp = node.get_clock().now().to_msg()
        pubs[topic].publish(msg)
        counts[topic] += 1
        next_t[topic] += 1.0 / RATES[topic][1]
    time.sleep(1.0)
    print("COUNTS " + json.dumps(counts), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


def run_counter() -> None:
    import rclpy
    from hiro_teach.recorder_node import message_class
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    rclpy.init()
    node = rclpy.create_node("bench_counter")
    counts = {t: 0 for t in RATES}

    def make_cb(topic: str):  # noqa: ANN202
        def cb(_data: bytes) -> None:
            counts[topic] += 1
        return cb

    for topic, (ty, _) in RATES.items():
        rel = ReliabilityPolicy.BEST_EFFORT if topic.startswith("/camera") else \
            ReliabilityPolicy.RELIABLE
        node.create_subscription(message_class(ty), topic, make_cb(topic),
                                 QoSProfile(depth=100, reliability=rel), raw=True)
    print("COUNTER READY", flush=True)
    signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt()))
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    print("COUNTS " + json.dumps(counts), flush=True)


def group_cpu_s(pgid: int) -> float:
    """utime + stime (s) of every live process in process group ``pgid``."""
    tick = os.sysconf("SC_CLK_TCK")
    total = 0.0
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            fields = Path(f"/proc/{entry}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[2]) == pgid:
            total += (int(fields[11]) + int(fields[12])) / tick
    return total


def spawn(argv: list[str], log: Path) -> subprocess.Popen:
    return subprocess.Popen(argv, stdout=log.open("wb"), stderr=subprocess.STDOUT,
                            start_new_session=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})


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
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)


def live(root: Path, seconds: float, depth: int) -> dict:
    import rclpy
    from ament_index_python.packages import get_package_prefix
    from rclpy.executors import SingleThreadedExecutor

    from hiro_interfaces.srv import StartEpisode, StopEpisode
    from hiro_msgs_py import topics as T
    from hiro_teach import bag_io

    exe = Path(get_package_prefix("hiro_teach")) / "lib" / "hiro_teach" / "recorder"
    rec_log, cnt_log, pub_log = root / "recorder.log", root / "counter.log", root / "pub.log"
    recorder = spawn([str(exe), "--ros-args", "-p", f"output_dir:={root}", "-p",
                      "session_name:=live"], rec_log)
    counter = spawn([sys.executable, __file__, "--counter"], cnt_log)
    procs = [recorder, counter]
    rclpy.init()
    node = rclpy.create_node("bench_control")
    ex = SingleThreadedExecutor()
    ex.add_node(node)

    def call(cli, req):  # noqa: ANN001, ANN202
        deadline = time.monotonic() + 30
        while not cli.service_is_ready() and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        fut = cli.call_async(req)
        while not fut.done() and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.01)
        return fut.result()

    try:
        wait_text(rec_log, "recorder ready", recorder, 30)
        wait_text(cnt_log, "COUNTER READY", counter, 30)
        start = call(node.create_client(StartEpisode, T.START_EPISODE),
                     StartEpisode.Request(task="bench"))
        assert start.success, start.message
        publisher = spawn([sys.executable, __file__, "--publisher", str(seconds),
                           "--publisher-depth", str(depth)], pub_log)
        procs.append(publisher)
        wait_text(pub_log, "PUBLISHING", publisher, 60)
        cpu0 = (group_cpu_s(recorder.pid), group_cpu_s(counter.pid), time.monotonic())
        out = wait_text(pub_log, "COUNTS", publisher, seconds + 60)
        cpu1 = (group_cpu_s(recorder.pid), group_cpu_s(counter.pid), time.monotonic())
        published = json.loads(out.split("COUNTS ", 1)[1].splitlines()[0])
        res = call(node.create_client(StopEpisode, T.STOP_EPISODE),
                   StopEpisode.Request(success_label=True))
        stop(counter)
        counted = json.loads(cnt_log.read_text().split("COUNTS ", 1)[1].splitlines()[0])
        with bag_io.open_episode(res.bag_path) as ep:
            recorded = {t: ep.topic_info(t).count if ep.topic_info(t) else 0 for t in RATES}
        wall = cpu1[2] - cpu0[2]
        return {"published": published, "recorded": recorded, "counted": counted,
                "dropped": int(res.dropped_count), "recorder_cpu": (cpu1[0] - cpu0[0]) / wall,
                "counter_cpu": (cpu1[1] - cpu0[1]) / wall, "wall_s": wall}
    finally:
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
    parser.add_argument("--publisher-depth", type=int, default=0,
                        help="history depth of the test publishers (0 = the HIRO QoS: "
                        "hiro_msgs_py.qos STATE_QOS/COMMAND_QOS, IMAGE_QOS for the camera)")
    args = parser.parse_args()
    if args.publisher is not None:
        run_publisher(args.publisher, args.publisher_depth)
        return 0
    if args.counter:
        run_counter()
        return 0
    seconds = args.seconds or (4.0 if args.quick else 20.0)
    live_seconds = args.live_seconds or (10.0 if args.quick else 60.0)
    root = Path(tempfile.mkdtemp(prefix="bench_teach_"))
    try:
        items = demo_mix(seconds)
        mb = sum(len(d) for _, _, d in items) / 1e6
        print(f"demo mix: {seconds:.0f} s = {len(items)} messages, {mb:.1f} MB")
        # Interleaved rounds (the machine is shared and noisy): each round times the bare
        # writer and the recorder back to back; the median of the per-round ratios is reported.
        rounds = 3
        bases, mines = [], []
        for k in range(rounds):
            bases.append(bare_writer(root / f"bare{k}", items))
            mines.append(recorder_path(root / f"rec{k}", items)[0])
            shutil.rmtree(root / f"bare{k}")
            shutil.rmtree(root / f"rec{k}")
        base, mine = min(bases), min(mines)
        ratios = sorted(b / m for b, m in zip(bases, mines, strict=True))
        print(f"bare rosbags Writer:        {mb / base:8.1f} MB/s  {len(items) / base:8.0f} msg/s (best of {rounds})")
        print(f"recorder write path:        {mb / mine:8.1f} MB/s  {len(items) / mine:8.0f} msg/s "
              f"(best of {rounds}; queue + writer thread + flush/fsync every 0.5 s)")
        ratio = ratios[len(ratios) // 2]
        print(f"throughput ratio recorder/bare: median {ratio:.2f} (rounds "
              f"{', '.join(f'{r:.2f}' for r in ratios)}; goal >= 0.50: "
              f"{'met' if ratio >= 0.5 else 'NOT met'}); demo mix needs "
              f"{mb / seconds:.1f} MB/s = {mb / seconds / (mb / mine):.2f} of the recorder's capacity")
        print(f"live recording over DDS, {live_seconds:.0f} s ...", flush=True)
        res = live(root, live_seconds, args.publisher_depth)
        lost_total = 0
        for topic in RATES:
            pub, rec, cnt = res["published"][topic], res["recorded"][topic], res["counted"][topic]
            lost_total += pub - rec
            print(f"  {topic:<22} published {pub:>7}  recorded {rec:>7}  lost {pub - rec:>5}  "
                  f"(bare subscriber got {cnt})")
        print(f"  recorder dropped (queue full): {res['dropped']}; lost in total: {lost_total}")
        print(f"  recorder CPU {res['recorder_cpu'] * 100:.1f} % of a core; bare raw subscriber "
              f"{res['counter_cpu'] * 100:.1f} %; ratio {res['recorder_cpu'] / max(res['counter_cpu'], 1e-9):.2f}")
    finally:
        shutil.rmtree(root, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
