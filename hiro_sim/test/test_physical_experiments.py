"""Fig. 9 (teach and replay, typing "GREAT"), the objects that stand in a stand, and the one
command that runs every physical experiment (``physical_experiments``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hiro_msgs_py.joints import NUM_JOINTS
from hiro_sim.experiments import physical, teach_replay, typing_great
from hiro_sim.objects.keyboard import KEY_PITCH_M, Keyboard
from hiro_sim.sim_runner import HandSimRunner
from hiro_sim.simulation import Simulation


def test_keyboard_follows_the_ansi_layout() -> None:
    kb = Keyboard()
    offsets = kb.key_offsets()
    assert len(offsets) == 15 and set("GREAT") <= set(offsets)
    np.testing.assert_allclose(offsets["A"], (0.0, 0.0), atol=1e-12)
    np.testing.assert_allclose(offsets["G"], (0.0, -4 * KEY_PITCH_M), atol=1e-12)  # home row, 4 keys right
    np.testing.assert_allclose(offsets["Q"], (KEY_PITCH_M, 0.25 * KEY_PITCH_M), atol=1e-12)  # top row, 1/4 left
    np.testing.assert_allclose(offsets["Z"], (-KEY_PITCH_M, -0.5 * KEY_PITCH_M), atol=1e-12)
    assert kb.stiffness * kb.actuation == pytest.approx(0.55)  # 55 gf at the actuation point
    assert 2 * kb.base[0] == pytest.approx(0.433) and 2 * kb.base[1] == pytest.approx(0.125)  # the paper's


def test_each_stroke_lands_where_measured() -> None:
    """The wearer's poses come from the hand's kinematics: how far each stroke's fingertip
    lands from its aim, measured (mm, margin 1 mm).  G and R land on their keys; A and E
    about half a cap off (the index roll at its 20 deg limit); T 11 mm short, off its 15 mm
    cap: the little finger cannot reach the top row there."""
    layout = typing_great.make_layout()
    errors = typing_great.layout_errors(typing_great.load_hand_model(), layout)
    measured_mm = {"A": 6.7, "E": 7.5, "G": 0.6, "R": 1.0, "T": 11.3}
    assert {c: round(e * 1e3, 1) for c, e in errors.items()} == pytest.approx(measured_mm, abs=1.0)
    for letter in "GREAT":
        assert layout.press[letter].shape == (NUM_JOINTS,)
        assert not np.allclose(layout.press[letter], layout.hover[letter])


def test_key_log_counts_each_press_once_in_order() -> None:
    log = typing_great.KeyLog(["G", "R"])
    depth = typing_great.KEYBOARD.actuation
    for d_g, d_r in [(0, 0), (1.2 * depth, 0), (1.5 * depth, 0), (0.8 * depth, 0), (0, 1.1 * depth), (1.1 * depth, 0)]:
        log.update(np.array([d_g, d_r]))
    # G held down across two samples and only half released counts once; R; then G again
    assert log.typed == ["G", "R", "G"]


@pytest.mark.slow
def test_typing_great_one_seed() -> None:
    outcome = typing_great.teach_and_replay(1)
    # measured: see typing_great's table in docs/results/physical.md (seed 1)
    assert outcome.demo_typed == MEASURED_TYPING[0], outcome
    assert outcome.typed == MEASURED_TYPING[1], outcome
    assert outcome.success == (outcome.typed == "GREAT")


MEASURED_TYPING = ("GRFEDA", "GVRFEDA")
"""Seed 1, measured (docs/results/physical.md): what the demonstration and the replay typed.
The little finger does not reach T on the top row; reaching for R and E the fingers' middle
phalanges press F and D below them; the replay adds V and a second G and R (the PID's
overshoot on the little finger's strokes)."""


@pytest.mark.parametrize("task", ["key", "tongs"])
def test_objects_stand_in_their_stand(task: str) -> None:
    """Left alone (hand open high above), the key and the tongs stay upright in the stand."""
    sim = Simulation(task, seed=1)
    start, quat = sim.object_pose()
    for _ in range(500):
        sim.step(np.zeros(NUM_JOINTS))
    end, quat_end = sim.object_pose()
    assert np.linalg.norm(end - start) < 0.002
    assert abs(float(np.dot(quat, quat_end))) > 0.999


def test_teach_replay_records_what_the_wearer_did(tmp_path: Path) -> None:
    runner = HandSimRunner(Simulation("toy_ball", seed=1))
    rec = teach_replay.teach(runner, "toy_ball", 1)
    assert rec.joints.shape == (len(rec.times), NUM_JOINTS)
    assert np.all(np.diff(rec.times) > 0)
    assert np.degrees(rec.joints[:, 5].max()) > 30.0  # the index PIP closed on the ball
    ok, detail, rms = teach_replay.replay(runner, "toy_ball", 1, rec)
    assert runner.mode.name == "POSITION"
    assert rms < MEASURED_TOY_BALL_RMS_DEG * 1.5, (rms, detail)
    assert ok == MEASURED_TOY_BALL_SEED_1, detail


MEASURED_TOY_BALL_RMS_DEG = 0.65
MEASURED_TOY_BALL_SEED_1 = False
"""Seed 1, measured (docs/results/physical.md): the replay tracks the recording to 0.65 deg
RMS (margin x1.5) and, like the demonstration, does not lift the ball (knocked off the table)."""


def test_runner_writes_physical_md(tmp_path: Path) -> None:
    assert physical.main(["--out", str(tmp_path), "--quick", "--only", "force"]) == 0
    text = (tmp_path / "physical.md").read_text()
    assert "## Fingertip force" in text and "ros2 run hiro_sim fingertip_force" in text
    assert "15 N" in text and "| experiment | paper |" in text
    assert (tmp_path / "fingertip_force.png").read_bytes()[:4] == b"\x89PNG"


def test_runner_refuses_unknown_experiments(tmp_path: Path) -> None:
    with pytest.raises(SystemExit):
        physical.main(["--out", str(tmp_path), "--only", "telekinesis"])
