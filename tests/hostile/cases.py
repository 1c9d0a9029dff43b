"""Hostile messages for the hostile-input tests: fixed cases and Hypothesis strategies (pure).

Every case carries exactly one defect, so the reason a node must give for refusing it is known
in advance (``Case.reason``, the driver's ``rejected_<reason>`` counter names).  Stamps are
drawn from zero, now and far in the future on every case: the nodes act on arrival and never
judge a stamp, so the stamp must change nothing about the refusal.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, TypeVar

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hiro_msgs_py.joints import JOINT_NAMES, NUM_JOINTS

T = TypeVar("T")

NON_FINITE = (math.nan, math.inf, -math.inf)
FUTURE_S = 10**9
"""A stamp about 30 years ahead of now."""

EXAMPLES = 40
"""Hypothesis examples per strategy: bounded so that a module runs in well under a minute."""

HYPOTHESIS = settings(
    max_examples=EXAMPLES,
    deadline=None,
    database=None,
    derandomize=True,  # the same cases every run: a failure is reproducible
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)

NAME_TEXT = st.text(alphabet=st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00"), max_size=40)
"""Any string a ROS string field carries (no surrogates, no NUL)."""


@dataclass(frozen=True)
class Case:
    """One hostile message and the reason it must be refused for."""

    label: str
    msg: Any
    reason: str


@dataclass
class Tally:
    """Cases tried per node, printed at the end of a module (``pytest -s`` shows it)."""

    node: str
    tried: dict[str, int] = field(default_factory=dict)

    def add(self, interface: str, n: int = 1) -> None:
        self.tried[interface] = self.tried.get(interface, 0) + n

    @property
    def total(self) -> int:
        return sum(self.tried.values())

    def line(self) -> str:
        parts = ", ".join(f"{k} {v}" for k, v in sorted(self.tried.items()))
        return f"HOSTILE {self.node}: {self.total} cases tried, all refused, node still serving ({parts})"


def stamp(kind: str) -> Any:
    """A builtin_interfaces/Time: ``zero``, ``now`` or ``future``."""
    from builtin_interfaces.msg import Time

    if kind == "zero":
        return Time()
    sec = int(time.time()) + (FUTURE_S if kind == "future" else 0)
    return Time(sec=min(sec, 2**31 - 1), nanosec=0)


STAMPS = st.sampled_from(("zero", "now", "future"))


def draw_all(strategy: st.SearchStrategy[T]) -> list[T]:
    """The strategy's examples (``HYPOTHESIS`` settings), collected by running ``given``."""
    out: list[T] = []

    @HYPOTHESIS
    @given(strategy)
    def collect(case: T) -> None:
        out.append(case)

    collect()
    return out


# --------------------------------------------------------------------------- JointState


def joint_state(names: Sequence[str], position: Sequence[float], stamp_kind: str = "zero", **fields: Any) -> Any:
    from sensor_msgs.msg import JointState

    msg = JointState(name=list(names), position=[float(v) for v in position], **fields)
    msg.header.stamp = stamp(stamp_kind)
    return msg


def joint_state_cases(lower: np.ndarray, upper: np.ndarray, *, subset_ok: bool) -> st.SearchStrategy[Case]:
    """JointStates with exactly one defect; values that are not the defect lie inside
    ``[lower, upper]`` but far from the middle, so an accepted one would visibly move the hand.

    Reasons (the driver's names): ``wrong_shape`` (position or velocity length != names),
    ``unknown_names`` (unknown or duplicated name, or a missing one unless ``subset_ok``),
    ``non_finite``, ``out_of_range``, ``empty`` (no joint named)."""
    lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)

    @st.composite
    def base(draw: Callable[..., Any]) -> tuple[list[str], list[float], str]:
        if subset_ok:
            names = draw(st.lists(st.sampled_from(JOINT_NAMES), min_size=1, max_size=NUM_JOINTS, unique=True))
        else:
            names = draw(st.permutations(JOINT_NAMES))
        values = []
        for n in names:
            i = JOINT_NAMES.index(n)
            frac = draw(st.floats(0.6, 0.95))
            values.append(float(lower[i] + frac * (upper[i] - lower[i])))
        return list(names), values, draw(STAMPS)

    @st.composite
    def non_finite(draw: Callable[..., Any]) -> Case:
        names, values, sk = draw(base())
        k = draw(st.integers(0, len(names) - 1))
        values[k] = draw(st.sampled_from(NON_FINITE))
        return Case("non_finite", joint_state(names, values, sk), "non_finite")

    @st.composite
    def out_of_range(draw: Callable[..., Any]) -> Case:
        names, values, sk = draw(base())
        k = draw(st.integers(0, len(names) - 1))
        i = JOINT_NAMES.index(names[k])
        beyond = draw(st.floats(0.05, 1e300))
        values[k] = float(upper[i] + beyond) if draw(st.booleans()) else float(lower[i] - beyond)
        return Case("out_of_range", joint_state(names, values, sk), "out_of_range")

    @st.composite
    def wrong_length(draw: Callable[..., Any]) -> Case:
        names, values, sk = draw(base())
        n = draw(st.integers(0, 40).filter(lambda n: n != len(names)))
        padded = (values * (n // max(len(values), 1) + 1))[:n]
        return Case("wrong_length", joint_state(names, padded, sk), "wrong_shape")

    @st.composite
    def wrong_velocity(draw: Callable[..., Any]) -> Case:
        names, values, sk = draw(base())
        n = draw(st.integers(1, 40).filter(lambda n: n != len(names)))
        return Case("wrong_velocity", joint_state(names, values, sk, velocity=[0.0] * n), "wrong_shape")

    @st.composite
    def unknown(draw: Callable[..., Any]) -> Case:
        names, values, sk = draw(base())
        bad = draw(NAME_TEXT.filter(lambda s: s not in JOINT_NAMES))
        k = draw(st.integers(0, len(names)))
        names.insert(k, bad)
        values.insert(k, values[0])
        return Case("unknown_name", joint_state(names, values, sk), "unknown_names")

    @st.composite
    def duplicate(draw: Callable[..., Any]) -> Case:
        names, values, sk = draw(base())
        k = draw(st.integers(0, len(names) - 1))
        names.append(names[k])
        values.append(values[k])
        return Case("duplicate_name", joint_state(names, values, sk), "unknown_names")

    @st.composite
    def missing(draw: Callable[..., Any]) -> Case:
        names, values, sk = draw(base())
        k = draw(st.integers(1, NUM_JOINTS - 1))  # keep the first k (never all, never none)
        return Case("missing_name", joint_state(names[:k], values[:k], sk), "unknown_names")

    kinds = [non_finite(), out_of_range(), wrong_length(), wrong_velocity(), unknown(), duplicate()]
    if not subset_ok:
        kinds.append(missing())
    return st.one_of(kinds)


def fixed_joint_state_cases(lower: np.ndarray, upper: np.ndarray, *, subset_ok: bool) -> list[Case]:
    """The named edge cases every joint-state interface gets (besides the strategy's)."""
    mid = [float(v) for v in (np.asarray(lower) + 0.8 * (np.asarray(upper) - np.asarray(lower)))]
    all_names = list(JOINT_NAMES)
    cases = [
        Case("empty", joint_state([], []), "empty" if subset_ok else "unknown_names"),
        Case("nan_all", joint_state(all_names, [math.nan] * NUM_JOINTS, "future"), "non_finite"),
        Case("+inf", joint_state(all_names, [math.inf, *mid[1:]], "now"), "non_finite"),
        Case("-inf", joint_state(all_names, [*mid[:-1], -math.inf]), "non_finite"),
        Case("huge", joint_state(all_names, [1e308] * NUM_JOINTS), "out_of_range"),
        Case("names_no_values", joint_state(all_names, []), "wrong_shape"),
        Case("values_no_names", joint_state([], mid), "wrong_shape"),
        Case("1000_values", joint_state(all_names, [0.0] * 1000), "wrong_shape"),
        Case("effort_short", joint_state(all_names, mid, effort=[0.0] * 3), "wrong_shape"),
        Case("empty_name", joint_state(["", *all_names[1:]], mid), "unknown_names"),
        Case("all_duplicated", joint_state([all_names[5]] * NUM_JOINTS, mid), "unknown_names"),
        Case("case_changed", joint_state([all_names[0].upper(), *all_names[1:]], mid), "unknown_names"),
    ]
    if not subset_ok:
        cases.append(Case("14_of_15", joint_state(all_names[:14], mid[:14]), "unknown_names"))
    return cases


# --------------------------------------------------------------------------- JointStep, PWM, modes


def joint_step(
    names: Sequence[str], steps: Sequence[bool], stamp_kind: str = "zero", direction: Sequence[int] = ()
) -> Any:
    from hiro_interfaces.msg import JointStep

    msg = JointStep(name=list(names), step=list(steps), direction=list(direction))
    msg.header.stamp = stamp(stamp_kind)
    return msg


@st.composite
def joint_step_cases(draw: Callable[..., Any]) -> Case:
    """All steps true (an accepted one raises every target); one defect in the names/sizes."""
    names = list(draw(st.permutations(JOINT_NAMES)))
    kind = draw(st.sampled_from(("unknown", "duplicate", "missing", "length")))
    if kind == "unknown":
        names.insert(draw(st.integers(0, NUM_JOINTS)), draw(NAME_TEXT.filter(lambda s: s not in JOINT_NAMES)))
        steps = [True] * len(names)
    elif kind == "duplicate":
        names.append(names[draw(st.integers(0, NUM_JOINTS - 1))])
        steps = [True] * len(names)
    elif kind == "missing":
        names = names[: draw(st.integers(0, NUM_JOINTS - 1))]
        steps = [True] * len(names)
    else:
        steps = [True] * draw(st.integers(0, 40).filter(lambda n: n != NUM_JOINTS))
    return Case(f"step_{kind}", joint_step(names, steps, draw(STAMPS)), "unknown_names")


def all_joint_step_cases() -> list[Case]:
    """The fixed ``joint_step`` edge cases and the strategy's (reason ``unknown_names``: the
    handlers count bad directions under it too)."""
    names = list(JOINT_NAMES)
    fixed = [
        Case("empty", joint_step([], []), "unknown_names"),
        Case("names_no_steps", joint_step(names, []), "unknown_names"),
        Case("steps_no_names", joint_step([], [True] * NUM_JOINTS, "future"), "unknown_names"),
        Case("1000_steps", joint_step(names, [True] * 1000), "unknown_names"),
        Case("duplicated", joint_step([names[0]] * NUM_JOINTS, [True] * NUM_JOINTS), "unknown_names"),
        Case("14_of_15", joint_step(names[:14], [True] * 14, "now"), "unknown_names"),
        Case("direction_short", joint_step(names, [True] * NUM_JOINTS, direction=[1] * 3), "unknown_names"),
        Case("direction_0", joint_step(names, [True] * NUM_JOINTS, "future", [0] * NUM_JOINTS), "unknown_names"),
        Case("direction_127", joint_step(names, [True] * NUM_JOINTS, direction=[127] * NUM_JOINTS), "unknown_names"),
        Case("direction_-128", joint_step(names, [True] * NUM_JOINTS, direction=[1] * 14 + [-128]), "unknown_names"),
    ]
    return fixed + draw_all(joint_step_cases())


def pwm(data: Sequence[float]) -> Any:
    from std_msgs.msg import Float64MultiArray

    return Float64MultiArray(data=list(data))


@st.composite
def pwm_cases(draw: Callable[..., Any]) -> Case:
    kind = draw(st.sampled_from(("length", "non_finite", "out_of_range")))
    duties = draw(st.lists(st.floats(-0.5, 0.5), min_size=NUM_JOINTS, max_size=NUM_JOINTS))
    if kind == "length":
        n = draw(st.integers(0, 64).filter(lambda n: n != NUM_JOINTS))
        duties = draw(st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=n, max_size=n))
        reason = "wrong_shape"
    elif kind == "non_finite":
        duties[draw(st.integers(0, NUM_JOINTS - 1))] = draw(st.sampled_from(NON_FINITE))
        reason = "non_finite"
    else:
        big = draw(st.floats(1.0, 1e300, exclude_min=True))
        duties[draw(st.integers(0, NUM_JOINTS - 1))] = big if draw(st.booleans()) else -big
        reason = "out_of_range"
    return Case(f"pwm_{kind}", pwm(duties), reason)


def all_pwm_cases() -> list[Case]:
    """The fixed ``pwm_command`` edge cases (max duty 1.0) and the strategy's."""
    zeros = [0.0] * NUM_JOINTS
    fixed = [
        Case("empty", pwm([]), "wrong_shape"),
        Case("14", pwm([0.5] * 14), "wrong_shape"),
        Case("16", pwm([0.5] * 16), "wrong_shape"),
        Case("1000", pwm([0.5] * 1000), "wrong_shape"),
        Case("nan", pwm([math.nan] * NUM_JOINTS), "non_finite"),
        Case("+inf", pwm([math.inf, *zeros[1:]]), "non_finite"),
        Case("-inf", pwm([*zeros[1:], -math.inf]), "non_finite"),
        Case("1.5", pwm([1.5, *zeros[1:]]), "out_of_range"),
        Case("-1.0001", pwm([*zeros[1:], -1.0001]), "out_of_range"),
        Case("max_float", pwm([1.7976931348623157e308] * NUM_JOINTS), "out_of_range"),
    ]
    return fixed + draw_all(pwm_cases())


def bad_modes() -> list[int]:
    """``SetMode`` modes no node knows (0-3 are DISARMED, TEACH, POSITION, PWM): fixed and drawn."""
    return [4, 5, 9, 127, 128, 254, 255, *draw_all(st.integers(4, 255))]


# --------------------------------------------------------------------------- Image

CAMERA_H, CAMERA_W = 160, 320
"""The camera's size (``hiro_msgs_py.tasks``), which the policy's model takes."""

OTHER_ENCODINGS = ("mono8", "mono16", "rgba8", "bgra8", "rgb16", "8UC3", "16UC1", "32FC1", "yuv422", "bayer_rggb8")
"""Real ROS encodings that are not the policy's (``rgb8``/``bgr8``)."""


def image(
    height: int, width: int, step: int, data: bytes | int, encoding: str = "rgb8", stamp_kind: str = "now"
) -> Any:
    """A sensor_msgs/Image with exactly these fields; ``data`` an int: that many grey bytes."""
    from sensor_msgs.msg import Image

    msg = Image(height=height, width=width, step=step, encoding=encoding, is_bigendian=0)
    msg.data = bytes([128]) * data if isinstance(data, int) else data
    msg.header.stamp = stamp(stamp_kind)
    return msg


def fixed_image_cases() -> list[Case]:
    """Named camera-sized images with one defect each (reason ``refused``)."""
    h, w, row = CAMERA_H, CAMERA_W, 3 * CAMERA_W
    n = h * row
    big = 2**32 - 1
    cases = [Case(f"encoding_{e}", image(h, w, row, n, e), "refused") for e in OTHER_ENCODINGS]
    cases += [
        Case("mono8_sized", image(h, w, w, h * w, "mono8"), "refused"),
        Case("rgba8_sized", image(h, w, 4 * w, 4 * h * w, "rgba8", "future"), "refused"),
        Case("encoding_empty", image(h, w, row, n, ""), "refused"),
        Case("encoding_RGB8", image(h, w, row, n, "RGB8"), "refused"),
        Case("encoding_space", image(h, w, row, n, "rgb8 ", "zero"), "refused"),
        Case("empty_message", image(0, 0, 0, b"", ""), "refused"),
        Case("empty_data", image(h, w, row, b""), "refused"),
        Case("height_0", image(0, w, row, n), "refused"),
        Case("width_0", image(h, 0, row, n, stamp_kind="zero"), "refused"),
        Case("step_0", image(h, w, 0, n), "refused"),
        Case("step_short", image(h, w, row - 1, h * (row - 1)), "refused"),
        Case("step_long", image(h, w, row + 1, n, stamp_kind="future"), "refused"),
        Case("data_short", image(h, w, row, n - 1), "refused"),
        Case("data_long", image(h, w, row, n + 1), "refused"),
        Case("height_more", image(h + 1, w, row, n), "refused"),
        Case("width_more", image(h, w + 1, row, n), "refused"),
        Case("height_huge", image(big, w, row, n), "refused"),
        Case("width_huge", image(h, big, row, n, stamp_kind="zero"), "refused"),
        Case("step_huge", image(h, w, big, n), "refused"),
        Case("all_huge", image(big, big, big, n, stamp_kind="future"), "refused"),
    ]
    return cases


@st.composite
def image_cases(draw: Callable[..., Any]) -> Case:
    """Images whose encoding is not rgb8/bgr8, or whose height, width, step and data length
    disagree (small sizes: the messages stay small)."""
    h, w = draw(st.integers(1, 64)), draw(st.integers(1, 64))
    kind = draw(st.sampled_from(("encoding", "short_step", "data_length", "zero_size")))
    sk, row = draw(STAMPS), 3 * w
    if kind == "encoding":
        enc = draw(st.one_of(st.sampled_from(OTHER_ENCODINGS), NAME_TEXT.filter(lambda s: s not in ("rgb8", "bgr8"))))
        return Case(f"image_{kind}", image(h, w, row, h * row, enc, sk), "refused")
    if kind == "short_step":
        step = draw(st.integers(0, row - 1))
        return Case(f"image_{kind}", image(h, w, step, h * step, stamp_kind=sk), "refused")
    step = row + draw(st.integers(0, 8))
    if kind == "data_length":
        n = draw(st.integers(0, h * step + 64).filter(lambda n: n != h * step))
        return Case(f"image_{kind}", image(h, w, step, n, stamp_kind=sk), "refused")
    h, w = (0, w) if draw(st.booleans()) else (h, 0)
    return Case(f"image_{kind}", image(h, w, step, h * step, stamp_kind=sk), "refused")
