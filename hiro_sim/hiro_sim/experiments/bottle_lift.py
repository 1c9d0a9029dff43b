"""The three-finger 3 kg lift (paper Fig. 5b/6b: "lifting 3 kg of water using three fingers").

Method: the ``bottle_lift`` scene (a 3 kg water bottle, ``hiro_sim.tasks.bottle_lift``) in the
pure ``Simulation``.  The virtual wearer's grasp of the bottle (thumb, index, middle) is the PID's
target, pushed ``squeeze_deg`` further on the closing joints so that the motors squeeze (a
person holding through the glove presses; the PID then holds the squeeze against the bottle).
The driver's controller (POSITION mode, the driver's PID preset, joints read through the
potentiometer model) closes the fingers while the rail follows the task's profile (descend,
dwell, lift 40 mm); then the rail stays up for ``hold_s`` more seconds.  Held = the bottle more
than 20 mm above its rest; the result is the longest such stretch.  Goal: held >= 5 s.

    ros2 run hiro_sim bottle_lift --out results/

``run(...)`` is the pure entry point (``BottleResult.markdown()``, ``.plot(path)``).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar, Final

import numpy as np

from hiro_driver.calibration import nominal_calibration
from hiro_driver.controller import HandController, Mode
from hiro_driver.driver_config import DriverConfig
from hiro_driver.limits import default_limits
from hiro_driver.pid_presets import DEFAULT_PRESET
from hiro_driver.sensor_model import PotentiometerModel
from hiro_msgs_py.joints import JOINT_INDEX, NUM_JOINTS
from hiro_sim.experiments.fingertip_force import MEASUREMENT_HEADER
from hiro_sim.experiments.report import TableResult, new_figure, save_figure
from hiro_sim.tasks.bottle_lift import BOTTLE

FINGERS: Final[tuple[str, ...]] = ("thumb", "index", "middle")
LIFT_THRESHOLD_M: Final[float] = 0.020
"""Held = the bottle at least this far above its rest."""
GOAL_HELD_S: Final[float] = 5.0
TITLE: Final[str] = "Three-finger 3 kg lift (paper Fig. 5b)"


@dataclass(frozen=True)
class BottleResult(TableResult):
    TITLE: ClassVar[str] = TITLE
    HEADER: ClassVar[tuple[str, ...]] = MEASUREMENT_HEADER

    held_s: float  # longest stretch with the bottle > 20 mm above its rest, s
    max_lift_mm: float
    mass_kg: float
    squeeze_deg: float
    pid_preset: str
    trace: np.ndarray  # (K, 3): time s, rail m, bottle height above rest m

    @property
    def held(self) -> bool:
        return self.held_s >= GOAL_HELD_S

    @property
    def meets_goal(self) -> bool:
        """Held for at least ``GOAL_HELD_S``."""
        return self.held

    def rows(self) -> list[list[object]]:
        return [
            [f"{self.mass_kg:g} kg bottle, thumb+index+middle: held", round(self.held_s, 2), "s", ">= 5 (Fig. 5b)"],
            [f"{self.mass_kg:g} kg bottle: max lift", round(self.max_lift_mm, 1), "mm", ""],
        ]

    def notes(self) -> str:
        return (
            f"`bottle_lift` scene, the wearer's three-finger grasp + {self.squeeze_deg:g} deg squeeze as the PID's "
            f"targets (preset `{self.pid_preset}`), rail on the task's profile then held up; held = longest "
            f"stretch with the bottle > {LIFT_THRESHOLD_M * 1e3:.0f} mm above its rest.  Goal: >= {GOAL_HELD_S:g} s."
        )

    def plot(self, path: Path) -> Path:
        fig, ax = new_figure(1, width=6.0)
        ax.plot(self.trace[:, 0], self.trace[:, 1] * 1e3, label="rail (mm)")
        ax.plot(self.trace[:, 0], self.trace[:, 2] * 1e3, label="bottle above rest (mm)")
        ax.axhline(LIFT_THRESHOLD_M * 1e3, color="k", ls=":", lw=0.8, label="held threshold")
        ax.set(xlabel="time (s)", ylabel="mm", title=f"{self.mass_kg:g} kg bottle: held {self.held_s:.1f} s")
        ax.legend()
        return save_figure(fig, path.parent, path.stem)


def longest_hold(times: np.ndarray, lift: np.ndarray, threshold: float = LIFT_THRESHOLD_M) -> float:
    """The longest stretch of ``times`` (s) with ``lift`` (m) above ``threshold``, s."""
    best, since = 0.0, None
    for t, z in zip(times.tolist(), lift.tolist(), strict=True):
        if z > threshold:
            since = t if since is None else since
            best = max(best, t - since)
        else:
            since = None
    return best


def run(
    *, seed: int = 0, squeeze_deg: float = 25.0, hold_s: float = 6.0, pid_preset: str = DEFAULT_PRESET
) -> BottleResult:
    """The 3 kg lift by the method of the module docstring."""
    from hiro_sim.simulation import Simulation  # MuJoCo scene loading only when needed
    from hiro_sim.wearer import VirtualWearer

    if not (math.isfinite(squeeze_deg) and squeeze_deg >= 0 and hold_s >= 0):
        raise ValueError(f"squeeze_deg and hold_s must be >= 0, got {squeeze_deg}, {hold_s}")
    sim = Simulation("bottle_lift", seed=seed)
    wearer = VirtualWearer("bottle_lift", seed)
    controller = HandController(DriverConfig(pid_preset=pid_preset).controller_config(), default_limits())
    calibration = nominal_calibration()
    pots = PotentiometerModel(calibration, seed=seed)
    lower, upper = controller.limits.lower, controller.limits.upper
    used = np.zeros(NUM_JOINTS, dtype=bool)
    for f in FINGERS:
        used[JOINT_INDEX[f"{f}_mcp_pitch"]] = used[JOINT_INDEX[f"{f}_pip"]] = True
    n_steps = max(1, round(0.002 / sim.timestep))
    t0 = sim.time
    z0 = sim.object_pose()[0][2]
    mass = BOTTLE.mass

    def measured() -> np.ndarray:
        return calibration.to_radians(pots.read(sim.joint_positions()))

    controller.set_mode(Mode.POSITION, 0.0, measured())
    trace = []
    end = wearer.duration + hold_s
    while sim.time - t0 < end:
        t = sim.time - t0
        tw = min(t, wearer.duration)
        plan = wearer.planned_targets(tw)
        squeeze = np.where(used & (wearer.closure(tw) > 0), math.radians(squeeze_deg), 0.0)
        controller.set_joint_targets(np.clip(plan + squeeze, lower, upper), t)
        sim.set_rail_target(float(wearer.rail.target(tw)))
        sim.step(controller.update(t, measured()), n_steps=n_steps)
        trace.append((t, sim.rail_state().position, sim.object_pose()[0][2] - z0))
    arr = np.array(trace)
    return BottleResult(
        longest_hold(arr[:, 0], arr[:, 2]), float(arr[:, 2].max() * 1e3), mass, squeeze_deg, pid_preset, arr
    )


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("results"), help="output folder")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--squeeze-deg", type=float, default=25.0, help="how far past the grasp the targets go, deg")
    parser.add_argument("--hold-s", type=float, default=6.0, help="how long the rail stays up after the lift, s")
    parser.add_argument("--pid-preset", default=DEFAULT_PRESET, help="the driver's PID preset (name or file)")
    args = parser.parse_args(argv)
    result = run(seed=args.seed, squeeze_deg=args.squeeze_deg, hold_s=args.hold_s, pid_preset=args.pid_preset)
    print(
        f"[bottle_lift] {result.mass_kg:g} kg, three fingers: held {result.held_s:.2f} s "
        f"(goal >= {GOAL_HELD_S:g} s), max lift {result.max_lift_mm:.1f} mm",
        flush=True,
    )
    result.write(
        args.out, "bottle_lift", f"ros2 run hiro_sim bottle_lift {' '.join(sys.argv[1:] if argv is None else argv)}"
    )
    result.plot(args.out / "bottle_lift.png")
    print(f"[bottle_lift] wrote {args.out}/bottle_lift.csv, .md, .png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
