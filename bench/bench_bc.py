"""hiro_bc benchmark: policy latency at 160x320 and training throughput, as ratios to baselines.

    source env.sh && python bench/bench_bc.py [--quick] [--threads N]

1. Preprocessing + inference latency of ``BcPolicy.infer`` (the exact code the policy node runs
   per image; pilotnet, 1 torch thread by default) on a 160x320 rgb8 frame, p50/p99, with the
   simulator stopped (the baseline) and while it runs on the other core.  ``--with-sim`` (the
   default when hiro_sim is installed): the real ``hiro_sim sim`` node (MuJoCo physics at
   500 Hz, camera rendered and published at 15 Hz, realtime), every thread of its process group
   pinned to the other core; ``--no-sim``: a stand-in, a single-threaded numpy matrix-multiply
   loop pinned there.  Blocks of 20 frames alternate with the load SIGSTOPped and SIGCONTed, so
   both conditions share the machine's background load.  Goal: p99 <= 11 ms (a third of 30 Hz).
2. Training samples/s of the real pipeline (``training.train``: memmapped cache of frames
   decoded from real MCAP bags, per-batch brightness augmentation and preprocessing, Adam step)
   against a synthetic in-memory loop with the same model, batch size and threads (random
   preprocessed tensors already in memory, same optimiser).  Goal: >= 80 %.
3. The machine's limit (``bc_speed``): training FLOPs per sample (forward + backward, counted)
   times samples/s against the cores' fp32 peak; then the library options on the training
   step (channels-last, bf16 autocast where the CPU has bf16, torch.compile), each with its
   speed and its largest relative difference to the plain step (kept only when faster and
   within ``bc_speed.TOLERANCE``).  ONNX Runtime is not installed here, so it is not tried.

The machine is shared and noisy: every figure is printed beside a baseline from the same run.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import bc_speed
from bench_report import BenchReport, Figure

from hiro_msgs_py.ros_isolation import isolate

isolate("HIRO_BENCH_DOMAIN_ID")  # loopback discovery, a ROS domain of its own (before any ROS import)

import numpy as np  # noqa: E402
import torch  # noqa: E402

from hiro_bc import checkpoint, synthetic  # noqa: E402
from hiro_bc.dataset import build_dataset, select_episodes  # noqa: E402
from hiro_bc.labels import LabelRule  # noqa: E402
from hiro_bc.model import ModelConfig, build_model, loss_function  # noqa: E402
from hiro_bc.policy_core import BcPolicy  # noqa: E402
from hiro_bc.training import TrainConfig, draw_batch, train, train_step  # noqa: E402
from hiro_msgs_py.launch import stop_process  # noqa: E402

BUSY = """
import os, numpy as np
try:
    os.sched_setaffinity(0, {%d})
except (AttributeError, OSError):
    pass
a = np.random.rand(256, 256)
while True:
    a = a @ a
    a /= np.abs(a).max() + 1e-9
"""


class Load:
    """The load on the other core: a process group that can be paused, resumed and stopped."""

    def __init__(self, name: str, popen: subprocess.Popen, stop=None) -> None:
        self.name, self.popen, self._stop = name, popen, stop

    def signal(self, sig: int) -> None:
        try:
            os.killpg(self.popen.pid, sig)
        except ProcessLookupError:
            pass

    def running(self) -> bool:
        return self.popen.poll() is None

    def stop(self) -> None:
        self.signal(signal.SIGCONT)
        if self._stop is not None:
            self._stop()
        else:
            stop_process(self.popen, signal.SIGKILL)


def busy_process(core: int) -> Load:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    popen = subprocess.Popen(
        [sys.executable, "-c", BUSY % core],
        env=env,
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    return Load("busy numpy loop (stand-in)", popen)


def pin_group(pgid: int, core: int) -> int:
    """Pin every thread of every process in process group ``pgid`` to ``core``; returns the
    number of threads pinned."""
    pinned = 0
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            if os.getpgid(int(proc.name)) != pgid:
                continue
            for task in (proc / "task").iterdir():
                os.sched_setaffinity(int(task.name), {core})
                pinned += 1
        except (ProcessLookupError, PermissionError, FileNotFoundError, OSError):
            continue
    return pinned


def sim_process(core: int, log: Path) -> Load:
    """The real ``hiro_sim sim`` node, realtime, camera at 15 Hz, pinned to ``core``."""
    from hiro_msgs_py import launch

    proc = launch.start(
        "hiro_sim",
        "sim",
        ["--ros-args", "-p", "time_mode:=realtime", "-p", "task:=cup", "-p", "camera_rate_hz:=15.0"],
        log_path=log,
        ready=r"sim ready",
        timeout=120.0,
    )
    time.sleep(1.0)  # let its threads start before pinning them
    threads = pin_group(proc.popen.pid, core)
    load = Load(f"hiro_sim sim (realtime, camera 15 Hz, {threads} threads)", proc.popen, proc.stop)
    return load


def latency_interleaved(policy: BcPolicy, n: int, load: Load, block: int = 20):
    """Alternate blocks of ``block`` frames with the load stopped (baseline) and running,
    so both conditions share the machine's background load.  Returns (idle, busy) arrays of
    (preprocess_ms, total_ms) per frame."""
    frames = [synthetic.synthetic_image(p) for p in np.linspace(0, 1, 16)]
    for f in frames[:5]:
        policy.infer(f)
    out: dict[bool, list[tuple[float, float]]] = {False: [], True: []}
    i = 0
    running = True
    while min(len(v) for v in out.values()) < n:
        running = not running
        load.signal(signal.SIGCONT if running else signal.SIGSTOP)
        time.sleep(0.15 if running else 0.05)  # the sim catches up after a pause
        for _ in range(block):
            r = policy.infer(frames[i % len(frames)])
            out[running].append((r.preprocess_ms, r.latency_ms))
            i += 1
    load.signal(signal.SIGCONT)
    if not load.running():
        raise RuntimeError(f"{load.name} exited during the measurement")
    return np.asarray(out[False]), np.asarray(out[True])


def sim_installed() -> bool:
    try:
        from hiro_msgs_py import launch

        launch.executable_path("hiro_sim", "sim")
        return True
    except Exception:  # noqa: BLE001 - not built / not sourced: fall back to the stand-in
        return False


def throughput_interleaved(data, model_cfg: ModelConfig, cfg: TrainConfig, steps: int):
    """Samples/s of the real step (``training.draw_batch``: memmapped cache -> brightness
    augmentation -> preprocessing, then ``training.train_step``) and of the same
    ``train_step`` on random tensors already in memory, alternated step by step."""
    torch.manual_seed(0)
    model = build_model(model_cfg).train()
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    loss_fn = loss_function(model_cfg.loss)
    xs = torch.randn(cfg.batch_size, 3, 160, 320)
    ys = (torch.rand(cfg.batch_size, 15) > 0.5).float()
    rng = np.random.default_rng(0)
    train_idx = np.arange(len(data))
    train_step(model, opt, loss_fn, xs, ys)  # warm-up
    real, synth, load = [], [], []
    for _ in range(steps):
        t0 = time.perf_counter()
        train_step(model, opt, loss_fn, xs, ys)
        t1 = time.perf_counter()
        x, y = draw_batch(data, train_idx, rng, cfg)
        t2 = time.perf_counter()
        train_step(model, opt, loss_fn, torch.from_numpy(x), torch.from_numpy(y))
        t3 = time.perf_counter()
        synth.append(t1 - t0)
        real.append(t3 - t1)
        load.append(t2 - t1)
    b = cfg.batch_size
    return b / np.median(real), b / np.median(synth), float(np.median(load))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer frames and steps (~1 minute)")
    ap.add_argument("--threads", type=int, default=1, help="torch threads for inference")
    ap.add_argument("--train-threads", type=int, default=2, help="torch threads for training")
    sim = ap.add_mutually_exclusive_group()
    sim.add_argument(
        "--with-sim",
        dest="with_sim",
        action="store_true",
        default=None,
        help="load the other core with the real hiro_sim sim node (default when installed)",
    )
    sim.add_argument("--no-sim", dest="with_sim", action="store_false", help="load it with a busy numpy loop instead")
    args = ap.parse_args()
    if args.with_sim is None:
        args.with_sim = sim_installed()
    n_frames = 100 if args.quick else 300
    steps = 4 if args.quick else 8
    batch = 75
    cores = os.cpu_count() or 1
    print(
        f"hiro_bc bench: torch {torch.__version__}, {cores} cores, "
        f"inference threads {args.threads}, training threads {args.train_threads}, batch {batch}, "
        f"load average at start {os.getloadavg()[0]:.1f} (other users' processes share the cores)"
    )

    with tempfile.TemporaryDirectory(prefix="bench_bc_") as tmp:
        tmpdir = Path(tmp)
        torch.manual_seed(0)
        model_cfg = ModelConfig()
        ckpt = checkpoint.save_checkpoint(
            tmpdir / "bench.pt", build_model(model_cfg), checkpoint.make_meta(model_cfg, LabelRule(), "bench", epoch=0)
        )
        policy = BcPolicy(ckpt, threads=args.threads)

        # 1. latency: this process on core 0, the simulator (or the busy stand-in) on the last core
        can_pin = hasattr(os, "sched_setaffinity") and cores > 1
        saved = os.sched_getaffinity(0) if can_pin else None
        if can_pin:
            os.sched_setaffinity(0, {0})
        other = cores - 1
        load = sim_process(other, tmpdir / "sim.log") if args.with_sim else busy_process(other)
        try:
            time.sleep(0.5)
            idle_rows, busy_rows = latency_interleaved(policy, n_frames, load)
        finally:
            load.stop()
            if saved is not None:
                os.sched_setaffinity(0, saved)
        pre_idle, idle = idle_rows[:, 0], idle_rows[:, 1]
        pre_busy, loaded = busy_rows[:, 0], busy_rows[:, 1]
        p = lambda a, q: float(np.percentile(a, q))  # noqa: E731
        pinned = f"pinned to core 0, load on core {other}" if can_pin else "not pinned"
        print(
            f"\n1. preprocessing + inference latency at 160x320 (BcPolicy.infer, ms; "
            f"{len(idle)} + {len(loaded)} frames, {pinned})"
        )
        print(f"   load: {load.name}")
        print(f"   {'condition':<34}{'p50':>8}{'p99':>8}{'max':>8}{'prep p50':>10}")
        what = "simulator" if args.with_sim else "busy loop"
        print(
            f"   {what + ' stopped (baseline)':<34}{p(idle, 50):>8.2f}{p(idle, 99):>8.2f}"
            f"{idle.max():>8.2f}{p(pre_idle, 50):>10.2f}"
        )
        print(
            f"   {what + ' running on other core':<34}{p(loaded, 50):>8.2f}{p(loaded, 99):>8.2f}"
            f"{loaded.max():>8.2f}{p(pre_busy, 50):>10.2f}"
        )
        print(
            f"   loaded/baseline ratio: p50 {p(loaded, 50) / p(idle, 50):.2f}x, "
            f"p99 {p(loaded, 99) / p(idle, 99):.2f}x; "
            f"goal p99 <= 11 ms with the {what}: {'met' if p(loaded, 99) <= 11.0 else 'NOT met'} "
            f"(p99 = {p(loaded, 99) / 11.0:.2f} of the budget)"
        )

        # 2. training throughput: real pipeline vs synthetic in-memory loop
        torch.set_num_threads(args.train_threads)
        rec = tmpdir / "rec"
        synthetic.write_session(rec, "session_bench", n_episodes=3, n_frames=60)
        data = build_dataset(select_episodes([rec]), LabelRule(), tmpdir / "cache")
        cfg = TrainConfig(batch_size=batch, threads=args.train_threads, val_fraction=0.0)
        real, base, load_s = throughput_interleaved(data, model_cfg, cfg, steps)
        print(
            f"\n2. training throughput (pilotnet, batch {batch}, {args.train_threads} threads, "
            f"{steps} alternated steps each, medians)"
        )
        print(f"   synthetic in-memory loop (baseline): {base:.1f} samples/s")
        print(
            f"   real pipeline (cached frames from bags -> augment -> preprocess -> step): "
            f"{real:.1f} samples/s (batch preparation {load_s * 1e3:.0f} ms)"
        )
        print(f"   ratio {real / base:.2f} (goal >= 0.80: {'met' if real / base >= 0.8 else 'NOT met'})")
        # and the whole train() run, as the executable does it (noisier: not alternated)
        keys = [e["key"] for e in data.episodes]
        full = train(
            data,
            keys,
            [],
            model_cfg,
            TrainConfig(
                epochs=1,
                steps_per_epoch=max(2, steps // 2),
                batch_size=batch,
                threads=args.train_threads,
                val_fraction=0.0,
            ),
            tmpdir / "run",
            progress=False,
            log=lambda _: None,
        )
        print(
            f"   training.train() epoch, end to end: {full.history[-1].samples_per_s:.1f} samples/s "
            f"({full.history[-1].samples_per_s / base:.2f} of the baseline)"
        )
        # 3. against the machine's limit, and the library options on the step
        loss_fn = loss_function(model_cfg.loss)
        x = torch.randn(batch, 3, 160, 320)
        y = (torch.rand(batch, 15) > 0.5).float()
        model = build_model(model_cfg)
        flops = bc_speed.train_flops_per_sample(model, loss_fn, x, y)
        peak, peak_text = bc_speed.peak_flops(args.train_threads)
        fraction = real * flops / peak if peak else float("nan")
        print(f"\n3. the machine's limit: {flops / 1e6:.1f} MFLOP per training sample (forward + backward)")
        print(f"   peak {peak / 1e9:.1f} GFLOP/s ({peak_text})")
        print(
            f"   real pipeline {real:.1f} samples/s = {real * flops / 1e9:.2f} GFLOP/s = {fraction:.1%} of the peak; "
            f"in-memory loop {base * flops / peak:.1%}"
        )
        options = bc_speed.try_options(model, loss_fn, x, y, steps)
        plain = options[0].samples_per_s
        print(f"   options on the in-memory step (median of {steps} steps; tolerance {bc_speed.TOLERANCE:g}):")
        for o in options:
            if not o.available:
                print(f"     {o.name:<26} not used: {o.note}")
                continue
            keep = o is options[0] or (o.samples_per_s > 1.05 * plain and o.max_rel_diff <= bc_speed.TOLERANCE)
            print(
                f"     {o.name:<26} {o.samples_per_s:7.1f} samples/s ({o.samples_per_s / plain:.2f}x), "
                f"max rel. diff {o.max_rel_diff:.1e}: {'keep' if keep else 'not kept'}"
            )
    print(f"\nload average at end {os.getloadavg()[0]:.1f}")

    command = "python bench/bench_bc.py" + (" --quick" if args.quick else "") + ("" if args.with_sim else " --no-sim")
    report = BenchReport("bench_bc", command, quick=args.quick)
    report.add(
        Figure(
            f"inference latency p99 (preprocessing + network), {what} on the other core",
            p(loaded, 99),
            "ms",
            "<= 11",
            bool(p(loaded, 99) <= 11.0),
            f"p99 with the {what} stopped (ms)",
            p(idle, 99),
            f"p50 {p(loaded, 50):.2f} ms; {len(loaded)} frames; inference threads {args.threads}",
        )
    )
    report.add(
        Figure(
            "training throughput, real pipeline / synthetic in-memory loop",
            float(real / base),
            "ratio",
            ">= 0.80",
            bool(real / base >= 0.8),
            "synthetic in-memory loop (samples/s)",
            float(base),
            f"real {real:.1f} samples/s; batch {batch}; {args.train_threads} threads",
        )
    )
    report.add(
        Figure(
            "training.train() epoch, end to end / synthetic loop",
            float(full.history[-1].samples_per_s / base),
            "ratio",
            baseline="synthetic in-memory loop (samples/s)",
            baseline_value=float(base),
            note=f"{full.history[-1].samples_per_s:.1f} samples/s",
        )
    )
    report.add(
        Figure(
            "training throughput as a fraction of the cores' fp32 peak",
            float(fraction),
            "fraction",
            baseline="peak (GFLOP/s)",
            baseline_value=float(peak / 1e9),
            note=f"{flops / 1e6:.1f} MFLOP/sample; {peak_text}",
        )
    )
    report.write()
    return 0


if __name__ == "__main__":
    sys.exit(main())
