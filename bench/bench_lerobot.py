"""Benchmark of ``export_lerobot`` (run: ``source env.sh && python bench/bench_lerobot.py``).

Export throughput (camera frames per second) against decoding the same bags alone, same run,
interleaved rounds: the baseline reads every episode's joint states and decodes every camera
image (``hiro_bc.episode_reader``, what any consumer of the bags pays); the export does that
and aligns, encodes the AV1 video, computes the statistics and writes the parquet tables and
metadata.  Goal: ratio >= 0.5 with the default codec (h264); the AV1 export (``--vcodec
libsvtav1``) is measured in the same rounds.  Also: each codec's error against the recorded
frames (decoded with PyAV), and the bytes per frame (video and table).

The bags are real rosbag2 MCAP bags written by ``hiro_bc.synthetic`` (160x320 rgb8 at 15 Hz,
joint states at 200 Hz).  ``--quick``: 2 episodes of 60 frames, 2 rounds (default 4 x 150, 5).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_report import BenchReport, Figure, fail  # noqa: E402

from hiro_bc import episode_reader, synthetic  # noqa: E402
from hiro_bc import lerobot_format as F  # noqa: E402
from hiro_bc.dataset import select_episodes  # noqa: E402
from hiro_bc.lerobot_export import export  # noqa: E402


def decode_alone(infos: list[episode_reader.EpisodeInfo]) -> int:
    frames = 0
    for info in infos:
        episode_reader.read_joint_states(info.path)
        for _, rgb in episode_reader.iter_images(info.path):
            frames += int(rgb.shape[0] > 0)
    return frames


def codec_error(dataset: Path, infos: list[episode_reader.EpisodeInfo]) -> tuple[float, float]:
    """Worst per-frame mean absolute error (grey levels) and lowest PSNR (dB) of the video."""
    import av

    worst_mae, worst_psnr = 0.0, float("inf")
    for e, info in enumerate(sorted(infos, key=lambda i: i.key)):
        chunk, file = F.video_file_index(e)
        path = dataset / F.VIDEO_PATH.format(video_key=F.IMAGE, chunk_index=chunk, file_index=file)
        with av.open(str(path)) as container:
            decoded = [f.to_ndarray(format="rgb24") for f in container.decode(video=0)]
        source = [rgb for _, rgb in episode_reader.iter_images(info.path)]
        if len(decoded) != len(source):
            fail(f"{path}: {len(decoded)} video frames for {len(source)} recorded frames")
        for got, src in zip(decoded, source, strict=True):
            diff = got.astype(np.float64) - src.astype(np.float64)
            worst_mae = max(worst_mae, float(np.abs(diff).mean()))
            worst_psnr = min(worst_psnr, 10 * np.log10(255.0**2 / max(float((diff**2).mean()), 1e-12)))
    return worst_mae, worst_psnr


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="2 episodes of 60 frames, 2 rounds")
    args = ap.parse_args()
    n_episodes, n_frames, rounds = (2, 60, 2) if args.quick else (4, 150, 5)
    report = BenchReport(
        "bench_lerobot", "python bench/bench_lerobot.py" + (" --quick" if args.quick else ""), quick=args.quick
    )
    with tempfile.TemporaryDirectory(prefix="bench_lerobot_") as tmp:
        root = Path(tmp)
        synthetic.write_session(root / "rec", "s1", n_episodes=n_episodes, n_frames=n_frames)
        infos = select_episodes([root / "rec"])
        total = n_episodes * n_frames
        decode_s: list[float] = []
        export_s: dict[str, list[float]] = {c: [] for c in F.VIDEO_CODECS}
        for r in range(rounds):
            t0 = time.perf_counter()
            if decode_alone(infos) != total:
                fail("decoding the bags gave another number of frames than was written")
            decode_s.append(time.perf_counter() - t0)
            for codec in F.VIDEO_CODECS:
                t0 = time.perf_counter()
                result = export(infos, root / f"{codec}{r}", vcodec=codec)
                export_s[codec].append(time.perf_counter() - t0)
                if result.frames != total:
                    fail(f"export wrote {result.frames} frames, the bags hold {total}")
        dec = statistics.median(decode_s)
        print(f"decode alone: {total / dec:.0f} frames/s (median of {rounds} rounds, {total} frames)")
        for codec, times in export_s.items():
            exp = statistics.median(times)
            ratio = dec / exp
            default = codec == F.DEFAULT_VIDEO_CODEC
            mae, psnr = codec_error(root / f"{codec}0", infos)
            video = sum(p.stat().st_size for p in (root / f"{codec}0" / "videos").rglob("*.mp4"))
            table = sum(p.stat().st_size for p in (root / f"{codec}0" / "data").rglob("*.parquet"))
            print(
                f"export --vcodec {codec}: {total / exp:.0f} frames/s, ratio {ratio:.2f}; codec "
                f"error: mean abs <= {mae:.2f} levels, PSNR >= {psnr:.1f} dB; "
                f"{video / total:.0f} B video + {table / total:.0f} B table a frame"
            )
            report.add(
                Figure(
                    f"export throughput / decoding the bags alone (--vcodec {codec})",
                    round(ratio, 3),
                    "ratio",
                    goal=">= 0.5" if default else "",
                    met=ratio >= 0.5 if default else None,
                    baseline="decode frames/s",
                    baseline_value=round(total / dec, 1),
                    note=f"export {total / exp:.0f} frames/s, {n_episodes} episodes x "
                    f"{n_frames} frames 160x320 at 15 Hz, median of {rounds} rounds",
                )
            )
            report.add(
                Figure(
                    f"codec error, worst frame, mean abs (--vcodec {codec})",
                    round(mae, 3),
                    "grey levels",
                    note=f"lowest PSNR {psnr:.1f} dB; synthetic frames",
                )
            )
            report.add(
                Figure(
                    f"exported bytes per frame (--vcodec {codec})",
                    round((video + table) / total),
                    "bytes",
                    note=f"video {video / total:.0f} B, table {table / total:.0f} B",
                )
            )
    report.write()
    return 0


if __name__ == "__main__":
    sys.exit(main())
