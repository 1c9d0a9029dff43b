"""Typing "GREAT" (paper Fig. 9g) by teach and replay, in-process (pure: MuJoCo, numpy).

The hand, palm down, hangs fixed over the paper's keyboard (``hiro_sim.objects.keyboard``:
the 15 letter keys of its left half on springs), its index fingertip 14 mm above A (the
wearer's hand resting over the keys).  Per seed:

1. **Teach.** TEACH (motors passive): the wearer's fingers in the glove type G-R-E-A-T, one
   finger per key (little: G and T, ring: R, middle: E, index: A), each stroke: reach over
   the key, press it 3 mm (the key actuates at 2 mm), lift, return.  The key poses come from
   the hand's own kinematics (a 3-DoF inverse of ``hiro_kinematics.fk`` per finger); the seed
   varies the stroke timing (+-15 %) and depth (+-0.5 mm).  The potentiometer reading is
   recorded at 100 Hz.
2. **Replay.** A fresh rig in POSITION; the recording is streamed as PID targets with its
   timing (what ``hiro_teach replay`` does).
3. **Score.** A key is pressed when its cap goes down past the actuation depth (and counts
   again only after it came back above half of it); success = the keys pressed, in order,
   are exactly G, R, E, A, T.

    ros2 run hiro_sim typing_great --out results/ [--seeds 1-10]
"""

from __future__ import annotations

import argparse
import sys
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import numpy as np

from hiro_driver.controller import Mode
from hiro_kinematics.fk import fingertip_positions
from hiro_kinematics.hand_model import HandModel, load_hand_model
from hiro_msgs_py.joints import FINGER_NAMES, JOINT_INDEX, NUM_JOINTS
from hiro_sim.experiments.grasp_taxonomy import GloveRig
from hiro_sim.experiments.report import new_figure, save_figure, seeds_option, write_table
from hiro_sim.experiments.rig import HandRig, rig_xml
from hiro_sim.objects.keyboard import Keyboard

WORD: Final[str] = "GREAT"
FINGER_FOR: Final[dict[str, str]] = {"G": "little", "R": "ring", "E": "middle", "A": "index", "T": "little"}
"""Which finger the wearer types each letter with (the hand rests with the index over A)."""
PALM_Z: Final[float] = 0.3
ANCHOR_DEG: Final[tuple[float, float, float]] = (0.0, 30.0, 50.0)
"""The pose the keyboard is placed from (``KEYBOARD_OFFSET_M``), (roll, pitch, pip) deg."""
WAIT_DEG: Final[tuple[float, float, float]] = (0.0, 10.0, 20.0)
"""Where the fingers wait, clear of the keys, between strokes, (roll, pitch, pip) deg."""
KEYBOARD_OFFSET_M: Final[tuple[float, float, float]] = (0.010, 0.010, 0.0)
"""Where the wearer rests the hand: A's cap top relative to the resting index fingertip, m
(chosen so that the strokes' poses reach their keys, ``layout_errors``, as nearly as the
fingers' reach allows)."""
PRESS_DEPTH_M: Final[float] = 0.005
HOVER_GAP_M: Final[float] = 0.006
"""Before a press the finger hovers this far above its key's cap, m."""
RECORD_RATE_HZ: Final[float] = 100.0
KEYBOARD: Final[Keyboard] = Keyboard()


def _pose(deg: tuple[float, float, float]) -> np.ndarray:
    """``(15,)`` rad: every finger but the thumb at ``deg`` (roll, pitch, pip)."""
    q = np.zeros(NUM_JOINTS)
    for f in FINGER_NAMES[1:]:
        j = JOINT_INDEX[f"{f}_mcp_roll"]
        q[j : j + 3] = np.radians(deg)
    return q


def finger_ik(hand: HandModel, finger: str, target: np.ndarray, q0: np.ndarray, iterations: int = 60) -> np.ndarray:
    """``(15,)``: ``q0`` with ``finger``'s (roll, pitch, pip) moved so that its tip reaches
    ``target`` (palm frame, m) as nearly as the joint limits allow (damped Gauss-Newton)."""
    i = FINGER_NAMES.index(finger)
    j = JOINT_INDEX[f"{finger}_mcp_roll"]
    lo, hi = hand.lower_limits[j : j + 3], hand.upper_limits[j : j + 3]
    q = q0.copy()
    for _ in range(iterations):
        tip = fingertip_positions(hand, q, check_limits=False)[i]
        err = target - tip
        if np.linalg.norm(err) < 1e-5:
            break
        jac = np.zeros((3, 3))
        for k in range(3):
            dq = q.copy()
            dq[j + k] += 1e-5
            jac[:, k] = (fingertip_positions(hand, dq, check_limits=False)[i] - tip) / 1e-5
        step = np.linalg.solve(jac.T @ jac + 1e-6 * np.eye(3), jac.T @ err)
        q[j : j + 3] = np.clip(q[j : j + 3] + step, lo, hi)
    return q


@dataclass(frozen=True)
class Layout:
    """Where A's cap top is (world, m), and per letter the hover and press poses ``(15,)``."""

    a_top: tuple[float, float, float]
    hover: dict[str, np.ndarray]
    press: dict[str, np.ndarray]


def layout_errors(hand: HandModel, layout: Layout) -> dict[str, float]:
    """Per letter, the largest distance between a fingertip pose of ``layout`` (hover or
    press) and its aim, m (the joint limits can keep a finger short of a key)."""
    offsets = KEYBOARD.key_offsets()
    out = {}
    for letter in sorted(set(WORD)):
        finger = FINGER_FOR[letter]
        i, r = FINGER_NAMES.index(finger), hand.finger(finger).links[-1].radius
        key = np.array([layout.a_top[0] + offsets[letter][0], layout.a_top[1] + offsets[letter][1], layout.a_top[2]])
        worst = 0.0
        for q, dz in ((layout.hover[letter], r + HOVER_GAP_M), (layout.press[letter], r - PRESS_DEPTH_M)):
            tip = fingertip_positions(hand, q)[i] + (0.0, 0.0, PALM_Z)
            worst = max(worst, float(np.linalg.norm(tip - key - (0.0, 0.0, dz))))
        out[letter] = worst
    return out


def make_layout(hand: HandModel | None = None, offset: tuple[float, float, float] = KEYBOARD_OFFSET_M) -> Layout:
    """The keyboard under the resting hand (A's cap top at the resting index fingertip plus
    ``offset``, m) and the wearer's poses for each letter (3-DoF inverse kinematics)."""
    hand = hand or load_hand_model()
    rest, wait = _pose(ANCHOR_DEG), _pose(WAIT_DEG)
    tip = fingertip_positions(hand, rest)[FINGER_NAMES.index("index")]
    a_top = (float(tip[0] + offset[0]), float(tip[1] + offset[1]), float(PALM_Z + tip[2] + offset[2]))
    offsets = KEYBOARD.key_offsets()
    hover, press = {}, {}
    for letter in set(WORD):
        finger = FINGER_FOR[letter]
        r = hand.finger(finger).links[-1].radius
        key = np.array([a_top[0] + offsets[letter][0], a_top[1] + offsets[letter][1], a_top[2] - PALM_Z])
        up = finger_ik(hand, finger, key + [0.0, 0.0, r + HOVER_GAP_M], rest)
        down = finger_ik(hand, finger, key + [0.0, 0.0, r - PRESS_DEPTH_M], up)
        j = JOINT_INDEX[f"{finger}_mcp_roll"]
        hover[letter], press[letter] = wait.copy(), wait.copy()  # the other fingers wait
        hover[letter][j : j + 3], press[letter][j : j + 3] = up[j : j + 3], down[j : j + 3]
    return Layout(a_top, hover, press)


def keyboard_fixture(layout: Layout):
    def add(root: ET.Element, palm: ET.Element) -> None:
        world = root.find("worldbody")
        assert world is not None
        KEYBOARD.add_mjcf(world, layout.a_top)

    return add


def _smooth(x: float) -> float:
    s = min(1.0, max(0.0, x))
    return s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)


def script(layout: Layout, seed: int) -> list[tuple[float, np.ndarray]]:
    """The wearer's keyframes ``(t s, (15,) rad)``: open -> rest, then one stroke per letter."""
    rng = np.random.default_rng([seed, 9])
    rest = _pose(WAIT_DEG)
    frames = [(0.0, np.zeros(NUM_JOINTS)), (0.6, rest), (0.9, rest)]
    t = 0.9
    for letter in WORD:
        scale = 1.0 + rng.uniform(-0.15, 0.15)
        hover, press = layout.hover[letter], layout.press[letter]
        # +-0.5 mm of depth: along the stroke from hover (6 mm above the cap) to press.
        deeper = press + rng.uniform(-0.0005, 0.0005) / (HOVER_GAP_M + PRESS_DEPTH_M) * (press - hover)
        for dt, q in ((0.35, hover), (0.2, deeper), (0.15, deeper), (0.2, hover), (0.3, rest)):
            t += dt * scale
            frames.append((t, q))
    frames.append((t + 0.5, rest))
    return frames


def sample(frames: list[tuple[float, np.ndarray]], t: float) -> np.ndarray:
    """The keyframes at ``t``: minimum-jerk between neighbours."""
    for (t0, q0), (t1, q1) in zip(frames, frames[1:], strict=False):
        if t <= t1:
            return q0 + _smooth((t - t0) / (t1 - t0)) * (q1 - q0)
    return frames[-1][1]


class KeyLog:
    """Key presses in order, from the key joints' depth (m, positive down)."""

    def __init__(self, letters: Sequence[str]) -> None:
        self.letters = list(letters)
        self.down = np.zeros(len(letters), dtype=bool)
        self.typed: list[str] = []

    def update(self, depth: np.ndarray) -> None:
        for k, letter in enumerate(self.letters):
            if not self.down[k] and depth[k] > KEYBOARD.actuation:
                self.down[k] = True
                self.typed.append(letter)
            elif self.down[k] and depth[k] < KEYBOARD.actuation / 2.0:
                self.down[k] = False


def _rig(layout: Layout) -> tuple[HandRig, np.ndarray, list[str]]:
    rig = HandRig(rig_xml(keyboard_fixture(layout), palm_pos=(0.0, 0.0, PALM_Z)))
    m = rig.model
    letters = list(KEYBOARD.key_offsets())
    qadr = np.array([m.jnt_qposadr[m.joint(f"key_{c}").id] for c in letters])
    return rig, qadr, letters


@dataclass(frozen=True)
class TypingOutcome:
    seed: int
    demo_typed: str
    typed: str

    @property
    def success(self) -> bool:
        return self.typed == WORD


def teach_and_replay(seed: int, layout: Layout | None = None) -> TypingOutcome:
    layout = layout or make_layout()
    frames = script(layout, seed)
    duration = frames[-1][0]
    period = 1.0 / RECORD_RATE_HZ
    rig, qadr, letters = _rig(layout)
    glove, log = GloveRig(rig), KeyLog(letters)
    rig.controller.set_mode(Mode.TEACH, rig.time)
    recording = []
    while rig.time < duration:
        glove.wear(rig.controller.limits.clip(sample(frames, rig.time)))
        recording.append(rig.measured_joints())
        for _ in range(max(1, round(period / rig.dt))):
            rig.run(rig.dt, keep_commanding=False)
            log.update(-rig.data.qpos[qadr])
    demo = "".join(log.typed)
    rig, qadr, letters = _rig(layout)
    log = KeyLog(letters)
    rig.position_mode(rig.controller.limits.clip(recording[0]))
    for q in recording:
        rig.set_targets(rig.controller.limits.clip(q))
        for _ in range(max(1, round(period / rig.dt))):
            rig.run(rig.dt)
            log.update(-rig.data.qpos[qadr])
    rig.run(0.5, on_tick=lambda r: log.update(-rig.data.qpos[qadr]))
    return TypingOutcome(seed, demo, "".join(log.typed))


@dataclass(frozen=True)
class TypingResult:
    outcomes: list[TypingOutcome]
    markdown: str
    files: list[Path]

    @property
    def successes(self) -> int:
        return sum(o.success for o in self.outcomes)


def run(out: Path, seeds: Sequence[int], command: str = "ros2 run hiro_sim typing_great") -> TypingResult:
    layout = make_layout()
    outcomes = []
    for seed in seeds:
        o = teach_and_replay(seed, layout)
        print(f"[typing_great] seed {seed}: demo typed {o.demo_typed!r}, replay typed {o.typed!r}", flush=True)
        outcomes.append(o)
    n = len(outcomes)
    rows: list[list[object]] = [[o.seed, o.demo_typed or "-", o.typed or "-", o.success] for o in outcomes]
    demo_ok = sum(o.demo_typed == WORD for o in outcomes)
    ok = sum(o.success for o in outcomes)
    rows.append(["total", f"{demo_ok}/{n}", f"{ok}/{n}", "paper: shown"])
    notes = (
        f"Palm down over the paper's 433 x 125 x 30 mm keyboard (15 letter keys, {KEYBOARD.travel * 1e3:.0f} mm "
        f"travel, actuation at {KEYBOARD.actuation * 1e3:.0f} mm and {KEYBOARD.key_force_n} N); the wearer "
        f"types {WORD} through the glove (recorded at {RECORD_RATE_HZ:.0f} Hz), the PID replays it; success = "
        f"exactly {'-'.join(WORD)} pressed in order.  Command: `{command}`."
    )
    csv_path, md_path = write_table(
        out, "typing_great", ["seed", "demonstration typed", "replay typed", "GREAT"], rows, f'Typing "{WORD}"', notes
    )
    fig, ax = new_figure(1, width=6.0)
    ax.bar(["demonstration", "replay"], [demo_ok / max(1, n), ok / max(1, n)], color=["tab:blue", "tab:orange"])
    ax.set(ylim=(0, 1.05), ylabel=f"typed {WORD} exactly, over {n} seeds", title=f'Fig. 9g: typing "{WORD}"')
    files = [csv_path, md_path, save_figure(fig, out, "typing_great")]
    return TypingResult(outcomes, md_path.read_text(), files)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("results"))
    parser.add_argument("--seeds", default="1-10", help="e.g. 1-10 or 1,2,5 (default 1-10)")
    args = parser.parse_args(argv)
    seeds = seeds_option(parser, args.seeds)
    command = "ros2 run hiro_sim typing_great " + " ".join(sys.argv[1:] if argv is None else argv)
    print(run(args.out, seeds, command.strip()).markdown)
    return 0


if __name__ == "__main__":
    sys.exit(main())


__all__ = [
    "WORD",
    "Layout",
    "TypingOutcome",
    "TypingResult",
    "finger_ik",
    "layout_errors",
    "make_layout",
    "run",
    "teach_and_replay",
]
