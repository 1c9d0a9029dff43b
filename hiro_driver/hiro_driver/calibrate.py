"""``calibrate``: record each joint's potentiometer range while the wearer moves it, write the
calibration YAML (``hiro_driver.calibration`` format).

The board is put in TEACH (motors off).  For every joint in turn::

    calibrate: joint index_pip: hold it at rest, then move it to its positive limit
               (flexion / abduction) and back, through its whole range   [recording 5.0 s]

* rest (the first ``--rest-s`` seconds, median) -> q = 0, i.e. ``offset``;
* the direction of the first clear excursion from rest -> ``sign``;
* the recorded ADC span -> ``scale = (upper - lower) / (adc_max - adc_min)`` with the joint's
  limits from the hand description (the wearer is asked to cover the whole range).

Joints not selected with ``--joints`` keep the values of ``--base`` (default: the installed
file).  Run with the driver stopped (the port is opened exclusively)::

    ros2 run hiro_driver calibrate --port /dev/ttyACM0 --output ~/hiro_calibration.yaml
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from hiro_driver.calibration import Calibration, default_calibration_path
from hiro_driver.errors import ConfigError, DriverError
from hiro_driver.limits import JointLimits, default_limits
from hiro_driver.link import BoardLink
from hiro_driver.protocol import BoardMode, MsgType, pack_mode
from hiro_driver.transport import SerialTransport
from hiro_msgs_py.joints import JOINT_INDEX, JOINT_NAMES

MIN_SPAN_COUNTS = 20


def fit_joint(samples: np.ndarray, rest_n: int, lower: float, upper: float) -> tuple[float, float, float]:
    """``(offset, scale, sign)`` of one joint from its ADC samples (first ``rest_n`` at rest)."""
    if samples.size <= rest_n:
        raise ConfigError("too few samples recorded")
    rest = float(np.median(samples[:rest_n]))
    lo, hi = float(np.min(samples)), float(np.max(samples))
    span = hi - lo
    if span < MIN_SPAN_COUNTS:
        raise ConfigError(
            f"the joint moved only {span:.0f} ADC counts (need >= {MIN_SPAN_COUNTS}): was it moved through its range?"
        )
    away = np.flatnonzero(np.abs(samples[rest_n:] - rest) > 0.25 * span)
    first = samples[rest_n + away[0]]
    sign = 1.0 if first > rest else -1.0
    return rest, (upper - lower) / span, sign


def record(link: BoardLink, seconds: float, rate_hz: float = 200.0) -> np.ndarray:
    """``(N, 15)`` raw ADC samples of the newest state at ``rate_hz`` for ``seconds``."""
    out = []
    last = -1
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        reading = link.latest()
        if reading is not None and reading.count != last:
            out.append(reading.adc)
            last = reading.count
        time.sleep(1.0 / rate_hz)
    return np.array(out)


def run(args: argparse.Namespace) -> int:
    base = Calibration.load(args.base or default_calibration_path())
    limits: JointLimits = default_limits()
    joints = JOINT_NAMES if args.joints == "all" else tuple(args.joints.split(","))
    unknown = [j for j in joints if j not in JOINT_INDEX]
    if unknown:
        print(f"calibrate: unknown joints {unknown}; expected {JOINT_NAMES}", file=sys.stderr)
        return 2
    link = BoardLink(SerialTransport(args.port, args.baud), base)
    link.start()
    deadline = time.monotonic() + 5.0
    while not link.connected and time.monotonic() < deadline:
        time.sleep(0.05)
    if not link.connected:
        link.stop()
        print(f"calibrate: no board on {args.port} ({link.stats.last_loss_reason})", file=sys.stderr)
        return 1
    offset, scale, sign = base.offset.copy(), base.scale.copy(), base.sign.copy()
    try:
        link.send_mode(BoardMode.TEACH)
        for name in joints:
            i = JOINT_INDEX[name]
            print(
                f"calibrate: joint {name}: hold it at rest, then move it to its positive "
                f"limit and back, through its whole range [recording {args.seconds:.1f} s]",
                flush=True,
            )
            if args.prompt:
                input("calibrate: press Enter to start ")
            rest = record(link, args.rest_s)
            moved = record(link, args.seconds)
            samples = np.concatenate([rest[:, i], moved[:, i]])
            offset[i], scale[i], sign[i] = fit_joint(samples, len(rest), limits.lower[i], limits.upper[i])
            print(
                f"calibrate: {name}: offset {offset[i]:.0f} counts, scale "
                f"{scale[i]:.6f} rad/count, sign {sign[i]:+.0f}",
                flush=True,
            )
    except (ConfigError, DriverError) as err:
        print(f"calibrate: failed: {err}", file=sys.stderr)
        return 1
    finally:
        link.stop(final_frames=link.frame(MsgType.SET_MODE, pack_mode(BoardMode.DISARMED)))
    result = Calibration(offset, scale, sign, base.adc_bits)
    result.save(args.output)
    print(f"calibrate: wrote {args.output}", flush=True)
    return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="calibrate", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--port", required=True)
    p.add_argument("--baud", type=int, default=1_000_000)
    p.add_argument("--output", type=Path, required=True)
    p.add_argument("--base", default="", help="calibration to start from (default: installed)")
    p.add_argument("--joints", default="all", help="comma-separated joint names, or 'all'")
    p.add_argument("--seconds", type=float, default=5.0, help="recording time per joint")
    p.add_argument("--rest-s", type=float, default=0.5, help="rest phase before the motion")
    p.add_argument("--prompt", action="store_true", help="wait for Enter before each joint")
    return run(p.parse_args(sys.argv[1:] if argv is None else argv))


if __name__ == "__main__":
    sys.exit(main())
