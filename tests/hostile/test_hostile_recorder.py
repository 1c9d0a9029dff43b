"""Hostile input over DDS to the installed ``recorder``: its episode services and the
``joint_states`` it records.

Services: requests out of turn (stop / discard while idle, start while recording) and text
that cannot be episode metadata (control characters, over-long fields; fixed and Hypothesis
cases) are refused with the reason, counted in ``/diagnostics`` (``requests_refused``), logged
throttled, create no episode, and a valid episode right after records and reads back.

Topics: the recorder keeps a faithful record of the wire (raw CDR), so hostile joint states
are in the bag; what must hold is that none of them reaches the training data
(``hiro_bc.episode_reader.read_joint_states``), that the bag stays readable as a whole
(``joint_trajectory`` counts them as ``malformed``), and that every valid one does reach it.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import strategies as st

from hiro_kinematics.hand_model import load_hand_model
from hiro_msgs_py import qos as Q
from hiro_msgs_py import topics as T
from hiro_msgs_py.conversions import arrays_to_joint_state
from hiro_msgs_py.joints import JOINT_NAMES
from hiro_teach import bag_io

from .cases import NAME_TEXT, Case, Tally, draw_all, fixed_joint_state_cases, joint_state_cases
from .rigs import DiagWatch, matched_publisher, publish_all

pytestmark = pytest.mark.e2e

TALLY = Tally("recorder")
CONTROL = [chr(c) for c in (*range(0, 32), *range(0x7F, 0xA0)) if c != 0]  # NUL cannot cross a ROS string


@pytest.fixture(scope="module", autouse=True)
def _report() -> Iterator[None]:
    yield
    print("\n" + TALLY.line())


class Rec:
    def __init__(self, proc: Any, ros: Any, session: Path) -> None:
        from std_srvs.srv import Trigger

        from hiro_interfaces.srv import StartEpisode, StopEpisode

        self.proc, self.ros, self.session = proc, ros, session
        self.start_cli = ros.node.create_client(StartEpisode, T.START_EPISODE)
        self.stop_cli = ros.node.create_client(StopEpisode, T.STOP_EPISODE)
        self.discard_cli = ros.node.create_client(Trigger, T.DISCARD_EPISODE)
        self.diag = DiagWatch(ros, "recorder: recording").attach()

    def start(self, task: str = "cup", operator: str = "op", notes: str = "") -> Any:
        from hiro_interfaces.srv import StartEpisode

        return self.ros.call(self.start_cli, StartEpisode.Request(task=task, operator_name=operator, notes=notes))

    def stop(self, success: bool = True, notes: str = "") -> Any:
        from hiro_interfaces.srv import StopEpisode

        return self.ros.call(self.stop_cli, StopEpisode.Request(success_label=success, notes=notes))

    def discard(self) -> Any:
        from std_srvs.srv import Trigger

        return self.ros.call(self.discard_cli, Trigger.Request())

    def refused(self) -> int:
        return int(self.diag.last().get("requests_refused", 0))


@pytest.fixture
def rec(start_exe: Any, ros_node: Any, tmp_path: Path) -> Rec:
    proc = start_exe(
        "hiro_teach",
        "recorder",
        ["--ros-args", "-p", f"output_dir:={tmp_path}", "-p", "session_name:=s", "-p", "diagnostics_rate_hz:=5.0"],
        ready="recorder ready",
    )
    r = Rec(proc, ros_node, tmp_path / "s")
    if not ros_node.spin_until(lambda: bool(r.diag.history), 15.0):
        pytest.fail(f"no /diagnostics from the recorder; output:\n{proc.tail()}")
    return r


@st.composite
def bad_text(draw: Any) -> tuple[str, str, str, str]:
    """(field, value, other fields valid) with a control character or an over-long value."""
    field = draw(st.sampled_from(("task", "operator", "notes")))
    if draw(st.booleans()):
        text = draw(NAME_TEXT)
        allowed = "\n\t" if field == "notes" else ""
        c = draw(st.sampled_from([c for c in CONTROL if c not in allowed]))
        k = draw(st.integers(0, len(text)))
        value, why = text[:k] + c + text[k:], "control characters"
    else:
        limit = 65536 if field == "notes" else 200
        value, why = "x" * draw(st.integers(limit + 1, limit + 5000)), "characters (at most"
    return field, value, why, f"text_{field}"


def test_episode_services(rec: Rec) -> None:
    t0 = time.monotonic()
    refused0 = rec.refused()
    n = 0

    def refuse(res: Any, why: str, label: str) -> None:
        nonlocal n
        n += 1
        assert not res.success and why in res.message, (label, res.message)

    # out of turn
    refuse(rec.stop(), "no episode is recording", "stop_idle")
    refuse(rec.stop(False, "notes"), "no episode is recording", "stop_idle_false")
    refuse(rec.discard(), "no episode is recording", "discard_idle")
    # text that cannot be metadata (start while idle)
    fixed = [
        ("task", "cup\x1b[31m", "control characters"),
        ("task", "cup\nfaucet", "control characters"),
        ("operator", "\x7falice", "control characters"),
        ("operator", "bob\u0085", "control characters"),
        ("notes", "bell\x07", "control characters"),
        ("task", "t" * 201, "characters (at most"),
        ("notes", "n" * 70000, "characters (at most"),
    ]
    drawn = draw_all(bad_text().map(lambda x: Case(x[3], x[:3], "refused")))
    for field, value, why in [*fixed, *(c.msg for c in drawn)]:
        kw = {"task": "cup", "operator": "op", "notes": "", field: value}
        refuse(rec.start(**kw), why, f"start_{field}")
    assert not bag_io.list_episodes(rec.session), "a refused start created an episode"

    # while recording: a second start, a stop whose notes are bad; the episode goes on
    res = rec.start(task="cup", operator="alice", notes="first")
    assert res.success, res.message
    refuse(rec.start(), "is recording", "start_recording")
    refuse(rec.stop(True, "bad\x1bnotes"), "control characters", "stop_bad_notes")
    refuse(rec.stop(True, "n" * 70000), "characters (at most", "stop_long_notes")
    d = rec.diag.wait(lambda d: int(d.get("requests_refused", 0)) >= refused0 + n, what=f"{n} refusals")
    assert d["state"] == "recording"
    rec.ros.spin_for(0.4)
    assert rec.refused() == refused0 + n
    lines = rec.proc.output().count(" refused (")
    assert 1 <= lines <= 3 * (1 + (time.monotonic() - t0) / 5.0), f"{lines} refusal log lines: not throttled"
    TALLY.add("episode services", n)

    # still serving: the open episode stops fine and reads back with its metadata
    stop = rec.stop(True, "done")
    assert stop.success, stop.message
    eps = bag_io.list_episodes(rec.session)
    assert [p.name for p in eps] == ["episode_0000"]
    with bag_io.open_episode(eps[0]) as ep:
        assert (ep.metadata.task, ep.metadata.operator, ep.metadata.success) == ("cup", "alice", "true")
        assert ep.metadata.notes == "first\ndone"
    assert rec.start(task="cup").success and rec.discard().success


def test_hostile_joint_states_never_reach_training_data(rec: Rec, ros_node: Any) -> None:
    from sensor_msgs.msg import JointState

    from hiro_bc.episode_reader import read_joint_states

    hand = load_hand_model(None)
    lo, hi = hand.lower_limits, hand.upper_limits
    from hiro_bc.episode_reader import JOINT_LIMIT_TOLERANCE_RAD

    def plausible(case: Case) -> bool:
        """An out-of-limit case within the reader's tolerance: a finger pushed past its stop,
        which a demonstration can hold (kept for training, so not hostile here)."""
        if case.reason != "out_of_range":
            return False
        q = dict(zip(case.msg.name, case.msg.position, strict=True))
        excess = [max(q[n] - hi[i], lo[i] - q[n]) for i, n in enumerate(JOINT_NAMES) if n in q]
        return max(excess) <= JOINT_LIMIT_TOLERANCE_RAD

    drawn = fixed_joint_state_cases(lo, hi, subset_ok=False) + draw_all(joint_state_cases(lo, hi, subset_ok=False))
    cases = [c for c in drawn if not plausible(c)]
    assert any(c.reason == "out_of_range" for c in cases)  # finite, beyond the limits: the reader drops them
    pub = matched_publisher(ros_node, JointState, T.JOINT_STATES, Q.STATE_QOS)
    assert rec.start(task="cup").success
    valid = [lo + (0.2 + 0.5 * k / len(cases)) * (hi - lo) for k in range(len(cases))]
    msgs = []
    for k, case in enumerate(cases):
        msgs.append(arrays_to_joint_state(valid[k], stamp_ns=time.time_ns()))
        msgs.append(case.msg)
    publish_all(ros_node, pub, msgs)
    rec.diag.wait(lambda d: d.get(f"written /{T.JOINT_STATES}") == str(len(msgs)), what="every message written")
    stop = rec.stop(True)
    assert stop.success and f"/{T.JOINT_STATES}={len(msgs)}" in stop.message and stop.dropped_count == 0, stop.message

    bag = Path(stop.bag_path)
    with bag_io.open_episode(bag) as ep:
        traj = ep.joint_trajectory()  # the whole bag stays readable
    assert len(traj) == len(msgs)
    # a subset of the joints (missing names, none at all) or a non-finite value is a readable
    # row with NaN in it; unusable names or lengths are the malformed rows
    readable = {"missing_name", "14_of_15", "empty"}
    assert traj.malformed == sum(
        c.reason in ("wrong_shape", "unknown_names") and c.label not in readable for c in cases
    )
    _, positions = read_joint_states(bag)  # what training sees
    np.testing.assert_array_equal(positions, np.asarray(valid))
    TALLY.add("joint_states", len(cases))

    assert rec.start(task="cup").success and rec.stop(True).success  # still serving
