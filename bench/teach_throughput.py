"""Part 1 of ``bench_teach.py``, write throughput: the recorder's write path (``Recorder``: bounded
queue -> writer thread -> rosbags MCAP, flushed + fsync'd every 0.5 s) against a bare ``rosbags``
Writer on the same demo mix (``teach_mix``), in interleaved rounds.  No ROS runtime: rosbags and
``hiro_teach`` (imported when called) in this process.
"""

from __future__ import annotations

import os
import shutil
import time
from pathlib import Path

from bench_report import Figure
from teach_mix import RATES, demo_mix


def bare_writer(path: Path, items) -> tuple[float, float]:  # noqa: ANN001
    """Seconds for the whole bag (open, connections, writes, close) and for the writes alone."""
    from rosbags.rosbag2 import StoragePlugin, Writer

    from hiro_teach.bag_io import make_typestore

    store = make_typestore()
    start = time.perf_counter()
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {t: w.add_connection(t, ty, typestore=store) for t, (ty, _) in RATES.items()}
        t0 = time.perf_counter()
        for topic, t, data in items:
            w.write(conns[topic], t, data)
        write_s = time.perf_counter() - t0
    return time.perf_counter() - start, write_s


def recorder_path(root: Path, items) -> tuple[float, float]:  # noqa: ANN001
    """The same for the recorder: start_episode .. stop_episode, and first offer .. last
    message written by the writer thread (flushes + fsyncs every 0.5 s included)."""
    from hiro_teach.episode_writer import TopicSpec
    from hiro_teach.recorder import Recorder, RecorderConfig

    rec = Recorder(
        RecorderConfig(output_dir=str(root), session_name="bench", flush_period_s=0.5, fsync=True, queue_size=2000)
    )
    specs = [TopicSpec(t, ty) for t, (ty, _) in RATES.items()]
    start = time.perf_counter()
    rec.start_episode(specs, task="bench")
    t0 = time.perf_counter()
    for topic, t, data in items:
        while rec.queue_fill > 0.9:  # producer faster than the disk: wait, never drop
            time.sleep(0.001)
        rec.offer(topic, t, data)
    while sum(rec.stats().written.values()) < len(items):
        time.sleep(0.001)
    write_s = time.perf_counter() - t0
    result = rec.stop_episode(success=True)
    elapsed = time.perf_counter() - start
    rec.close()
    assert result.message_count == len(items) and result.dropped_count == 0, result
    return elapsed, write_s


def throughput(root: Path, seconds: float, rounds: int) -> Figure:
    """Print the recorder's write throughput against a bare rosbags Writer (same run); returns
    the headline ratio as a figure."""
    items = demo_mix(seconds)
    mb = sum(len(d) for _, _, d in items) / 1e6
    print(
        f"demo mix: {seconds:.0f} s = {len(items)} messages, {mb:.1f} MB; {rounds} rounds "
        f"(load average {os.getloadavg()[0]:.2f})"
    )
    # Interleaved rounds (the machine is shared and noisy): each round times the bare writer
    # and the recorder back to back; medians of the per-round ratios are reported.
    bare, mine = [], []
    for k in range(rounds):
        bare.append(bare_writer(root / f"bare{k}", items))
        mine.append(recorder_path(root / f"rec{k}", items))
        shutil.rmtree(root / f"bare{k}")
        shutil.rmtree(root / f"rec{k}")
    steady = sorted(b[1] / m[1] for b, m in zip(bare, mine, strict=True))
    whole = sorted(b[0] / m[0] for b, m in zip(bare, mine, strict=True))
    b_w, m_w = min(b[1] for b in bare), min(m[1] for m in mine)
    print(f"bare rosbags Writer, writes:  {mb / b_w:8.1f} MB/s  {len(items) / b_w:8.0f} msg/s (best of {rounds})")
    print(
        f"recorder write path:          {mb / m_w:8.1f} MB/s  {len(items) / m_w:8.0f} msg/s "
        f"(best of {rounds}; queue + writer thread + flush/fsync every 0.5 s)"
    )
    ratio = steady[len(steady) // 2]
    print(
        f"throughput ratio recorder/bare (writes): median {ratio:.2f} (rounds "
        f"{', '.join(f'{r:.2f}' for r in steady)}; goal >= 0.50: "
        f"{'met' if ratio >= 0.5 else 'NOT met'}); demo mix needs {mb / seconds:.1f} MB/s = "
        f"{mb / seconds / (mb / m_w):.2f} of the recorder's capacity"
    )
    fixed_b = sorted((b[0] - b[1]) * 1e3 for b in bare)[rounds // 2]
    fixed_m = sorted((m[0] - m[1]) * 1e3 for m in mine)[rounds // 2]
    print(
        f"per-episode fixed cost (median): recorder start+stop {fixed_m:.0f} ms (bag, sidecar, "
        f"session.yaml, fsyncs) vs bare open+close {fixed_b:.0f} ms; whole-episode ratio for "
        f"this {seconds:.0f} s episode: median {whole[len(whole) // 2]:.2f} "
        f"(rounds {', '.join(f'{r:.2f}' for r in whole)})"
    )
    return Figure(
        "write throughput, recorder / bare rosbags Writer (writes)",
        float(ratio),
        "ratio",
        ">= 0.50",
        bool(ratio >= 0.5),
        "bare rosbags Writer, same messages (msg/s, best round)",
        float(len(items) / b_w),
        f"recorder {len(items) / m_w:.0f} msg/s; median of {rounds} interleaved rounds; {seconds:.0f} s demo mix",
    )
