"""hiro_bc benchmark: policy latency at 160x320 and training throughput, as ratios to baselines.

    source env.sh && python bench/bench_bc.py [--quick] [--threads N]

1. Preprocessing + inference latency of ``BcPolicy.infer`` (the exact code the policy node runs
   per image; pilotnet, 1 torch thread by default) on a 160x320 rgb8 frame, p50/p99, first on an
   idle machine (the baseline), then while a CPU-busy process runs on the other core.  The
   simulator does not exist yet: the busy process is a stand-in, a single-threaded numpy
   matrix-multiply loop pinned to the other core.  Goal: p99 <= 11 ms (a third of 30 Hz).
2. Training samples/s of the real pipeline (``training.train``: memmapped cache of frames
   decoded from real MCAP bags, per-batch brightness augmentation and preprocessing, Adam step)
   against a synthetic in-memory loop with the same model, batch size and threads (random
   preprocessed tensors already in memory, same optimiser).  Goal: >= 80 %.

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

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(150 + os.getpid() % 50))

import numpy as np  # noqa: E402
import torch  # noqa: E402
from hiro_bc.dataset import build_dataset, select_episodes  # noqa: E402
from hiro_bc.labels import LabelRule  # noqa: E402
from hiro_bc.model import ModelConfig, build_model, loss_function  # noqa: E402
from hiro_bc.policy_core import BcPolicy  # noqa: E402
from hiro_bc.training import TrainConfig, draw_batch, train, train_step  # noqa: E402

from hiro_bc import checkpoint, synthetic  # noqa: E402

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


def busy_process(core: int) -> subprocess.Popen:
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    return subprocess.Popen([sys.executable, "-c", BUSY % core], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def latency_interleaved(policy: BcPolicy, n: int, busy: subprocess.Popen, block: int = 20):
    """Alternate blocks of ``block`` frames with the busy process stopped (baseline) and running,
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
        busy.send_signal(signal.SIGCONT if running else signal.SIGSTOP)
        time.sleep(0.05)
        for _ in range(block):
            r = policy.infer(frames[i % len(frames)])
            out[running].append((r.preprocess_ms, r.latency_ms))
            i += 1
    busy.send_signal(signal.SIGCONT)
    return np.asarray(out[False]), np.asarray(out[True])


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
    args = ap.parse_args()
    n_frames = 100 if args.quick else 300
    steps = 4 if args.quick else 8
    batch = 75
    cores = os.cpu_count() or 1
    print(f"hiro_bc bench: torch {torch.__version__}, {cores} cores, "
          f"inference threads {args.threads}, training threads {args.train_threads}, batch {batch}, "
          f"load average at start {os.getloadavg()[0]:.1f} (other users' processes share the cores)")

    with tempfile.TemporaryDirectory(prefix="bench_bc_") as tmp:
        tmpdir = Path(tmp)
        torch.manual_seed(0)
        model_cfg = ModelConfig()
        ckpt = checkpoint.save_checkpoint(
            tmpdir / "bench.pt", build_model(model_cfg),
            checkpoint.make_meta(model_cfg, LabelRule(), "bench", epoch=0))
        policy = BcPolicy(ckpt, threads=args.threads)

        # 1. latency: this process on core 0, the busy stand-in on the last core
        can_pin = hasattr(os, "sched_setaffinity") and cores > 1
        saved = os.sched_getaffinity(0) if can_pin else None
        if can_pin:
            os.sched_setaffinity(0, {0})
        busy = busy_process(core=cores - 1)
        try:
            time.sleep(0.5)
            idle_rows, busy_rows = latency_interleaved(policy, n_frames, busy)
        finally:
            busy.kill()
            busy.wait()
            if saved is not None:
                os.sched_setaffinity(0, saved)
        pre_idle, idle = idle_rows[:, 0], idle_rows[:, 1]
        pre_busy, loaded = busy_rows[:, 0], busy_rows[:, 1]
        p = lambda a, q: float(np.percentile(a, q))  # noqa: E731
        pinned = f"pinned to core 0, busy loop on core {cores - 1}" if can_pin else "not pinned"
        print(f"\n1. preprocessing + inference latency at 160x320 (BcPolicy.infer, ms; "
              f"{len(idle)} + {len(loaded)} frames, {pinned})")
        print(f"   {'condition':<34}{'p50':>8}{'p99':>8}{'max':>8}{'prep p50':>10}")
        print(f"   {'busy loop stopped (baseline)':<34}{p(idle, 50):>8.2f}{p(idle, 99):>8.2f}"
              f"{idle.max():>8.2f}{p(pre_idle, 50):>10.2f}")
        print(f"   {'busy numpy loop on other core':<34}{p(loaded, 50):>8.2f}{p(loaded, 99):>8.2f}"
              f"{loaded.max():>8.2f}{p(pre_busy, 50):>10.2f}")
        print(f"   busy/baseline ratio: p50 {p(loaded, 50) / p(idle, 50):.2f}x, "
              f"p99 {p(loaded, 99) / p(idle, 99):.2f}x; "
              f"goal p99 <= 11 ms with the busy loop: {'met' if p(loaded, 99) <= 11.0 else 'NOT met'} "
              f"(p99 = {p(loaded, 99) / 11.0:.2f} of the budget)")

        # 2. training throughput: real pipeline vs synthetic in-memory loop
        torch.set_num_threads(args.train_threads)
        rec = tmpdir / "rec"
        synthetic.write_session(rec, "session_bench", n_episodes=3, n_frames=60)
        data = build_dataset(select_episodes([rec]), LabelRule(), tmpdir / "cache")
        cfg = TrainConfig(batch_size=batch, threads=args.train_threads, val_fraction=0.0)
        real, base, load_s = throughput_interleaved(data, model_cfg, cfg, steps)
        print(f"\n2. training throughput (pilotnet, batch {batch}, {args.train_threads} threads, "
              f"{steps} alternated steps each, medians)")
        print(f"   synthetic in-memory loop (baseline): {base:.1f} samples/s")
        print(f"   real pipeline (cached frames from bags -> augment -> preprocess -> step): "
              f"{real:.1f} samples/s (batch preparation {load_s * 1e3:.0f} ms)")
        print(f"   ratio {real / base:.2f} (goal >= 0.80: {'met' if real / base >= 0.8 else 'NOT met'})")
        # and the whole train() run, as the executable does it (noisier: not alternated)
        keys = [e["key"] for e in data.episodes]
        full = train(data, keys, [], model_cfg,
                     TrainConfig(epochs=1, steps_per_epoch=max(2, steps // 2), batch_size=batch,
                                 threads=args.train_threads, val_fraction=0.0),
                     tmpdir / "run", progress=False, log=lambda _: None)
        print(f"   training.train() epoch, end to end: {full.history[-1].samples_per_s:.1f} samples/s "
              f"({full.history[-1].samples_per_s / base:.2f} of the baseline)")
    print(f"\nload average at end {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
