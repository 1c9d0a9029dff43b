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
from typing import Any

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hiro_msgs_py.joints import JOINT_NAMES, NUM_JOINTS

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


def draw_all(strategy: st.SearchStrategy[Case]) -> list[Case]:
    """The strategy's examples (``HYPOTHESIS`` settings), collected by running ``given``."""
    out: list[Case] = []

    @HYPOTHESIS
    @given(strategy)
    def collect(case: Case) -> None:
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
