"""The virtual wearer against the physics: in-process (pure Simulation + HandSimRunner in
TEACH) and end-to-end (the installed ``sim`` and ``wearer`` executables over real DDS, with
and without the recorder)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from hiro_sim.sim_runner import HandSimRunner
from hiro_sim.simulation import Simulation
from hiro_sim.wearer import VirtualWearer, run_episode

from hiro_sim import wearer as wearer_module


def test_in_process_wearer_episode_moves_hand_and_rail_in_teach() -> None:
    runner = HandSimRunner(Simulation("cup", seed=3))
    runner.reset("cup", 3)
    wearer = VirtualWearer("cup", 3)
    trace: list[tuple[float, np.ndarray, float]] = []
    result = run_episode(runner, wearer, trace=trace)
    assert result.duration == pytest.approx(wearer.duration, abs=0.02)
    assert runner.mode.name == "TEACH" and runner.sim.glove_active
    rails = np.array([r for _, _, r in trace])
    joints = np.array([q for _, q, _ in trace])
    assert rails.max() == pytest.approx(wearer.rail.start_height, abs=0.003)
    assert rails.min() == pytest.approx(wearer.rail.grasp_height, abs=0.003)
    # the glove curled the fingers the way the wearer asked (within the contact squeeze)
    pip = [5, 8, 11, 14]
    assert np.degrees(joints[-1, pip]).min() > 45.0
    assert runner.controller.update(runner.sim.time, runner.measured).tolist() == [0.0] * 15


def test_in_process_wearer_lifts_the_cup() -> None:
    """The glove (force-limited to the motors' 0.784 N*m) hooks the mug's handle and the rail
    lifts it: the task's own detector (> 20 mm, held 2 s) says success for each seed."""
    runner = HandSimRunner(Simulation("cup", seed=3))
    details = []
    for seed in (3, 4, 5):
        runner.reset("cup", seed)
        result = run_episode(runner, VirtualWearer("cup", seed))
        details.append((seed, result.success, result.detail))
    assert all(ok for _, ok, _ in details), details


@pytest.mark.parametrize(("task", "seed"), [("wire_ball", 6), ("foam_rotate", 3), ("faucet", 2)])
def test_in_process_wearer_succeeds_on_the_other_tasks(task: str, seed: int) -> None:
    """The hook (wire ball), the three lower fingers' strokes (foam) and the little finger's
    regrasp strokes (faucet) succeed by the task's own detector (README: 7/10, 8/10, 7/10)."""
    runner = HandSimRunner(Simulation(task, seed=seed))
    runner.reset(task, seed)
    result = run_episode(runner, VirtualWearer(task, seed))
    assert result.success, result.detail


def test_faucet_fails_when_the_fingers_do_not_move(monkeypatch: pytest.MonkeyPatch) -> None:
    """The same faucet episodes (rail profile, open hand) without the fingers' strokes: the
    descent to the handle and the dwell must not count as unscrewing."""
    monkeypatch.setattr(wearer_module.VirtualWearer, "_manipulation", lambda self, t, grasp: grasp)
    runner = HandSimRunner(Simulation("faucet", seed=1))
    for seed in (1, 2, 3):
        runner.reset("faucet", seed)
        wearer = VirtualWearer("faucet", seed)
        trace: list[tuple[float, np.ndarray, float]] = []
        result = run_episode(runner, wearer, trace=trace)
        assert not result.success, (seed, result.detail)
        still = np.array([q for _, q, _ in trace])
        assert np.abs(still).max() < np.radians(3.0)  # the fingers really stayed open
        assert min(r for _, _, r in trace) == pytest.approx(wearer.rail.grasp_height, abs=0.003)


@pytest.mark.e2e
@pytest.mark.slow
def test_wearer_node_drives_the_sim_node(start_exe) -> None:
    start_exe("hiro_sim", "sim", ["--ros-args", "-p", "time_mode:=fast", "-p", "task:=cup",
                                  "-p", "camera_rate_hz:=0.0"], ready=r"sim ready")
    wearer = start_exe("hiro_sim", "wearer",
                       ["--ros-args", "-p", "tasks:=[cup]", "-p", "episodes_per_task:=1",
                        "-p", "record:=false", "-p", "seed:=4"], ready=None)
    wearer.wait_for_output(r"\[wearer\] done: cup [01]/1", timeout=90.0)
    out = wearer.output()
    for phase in ("approaching", "grasping", "lifting", "holding"):
        assert f"[cup 1/1] {phase} ..." in out
    assert re.search(r"\[cup 1/1\] (success|failure) \(lift", out)
    assert wearer.popen.wait(timeout=10) == 0


@pytest.mark.e2e
@pytest.mark.slow
def test_wearer_records_through_the_recorder(start_exe, tmp_path: Path) -> None:
    start_exe("hiro_sim", "sim", ["--ros-args", "-p", "time_mode:=fast", "-p", "task:=cup",
                                  "-p", "camera_rate_hz:=15.0"], ready=r"sim ready")
    start_exe("hiro_teach", "recorder", ["--ros-args", "-p", f"output_dir:={tmp_path}",
                                         "-p", "session_name:=wearer_test"], ready=None)
    wearer = start_exe("hiro_sim", "wearer",
                       ["--ros-args", "-p", "tasks:=[foam_grasp]", "-p", "episodes_per_task:=1",
                        "-p", "seed:=2", "-p", "service_timeout_s:=30.0"], ready=None)
    wearer.wait_for_output(r"\[wearer\] done: foam_grasp [01]/1", timeout=150.0)
    saved = re.search(r"saved (\S+) \((\d+) messages, (\d+) dropped\)", wearer.output())
    assert saved, wearer.output()
    assert int(saved.group(2)) > 100 and int(saved.group(3)) == 0
    assert Path(saved.group(1)).exists()
    assert wearer.popen.wait(timeout=10) == 0
    # Read the bag back: a demonstration like one on the real hand.
    from hiro_teach.bag_io import list_episodes, open_episode

    outcome = re.search(r"\[foam_grasp 1/1\] (success|failure)", wearer.output())
    assert outcome
    (episode_dir,) = list_episodes(tmp_path / "wearer_test")
    with open_episode(episode_dir) as episode:
        meta = episode.metadata
        assert (meta.task, meta.operator) == ("foam_grasp", "virtual_wearer")
        assert meta.success == ("true" if outcome.group(1) == "success" else "false")
        assert episode.topics["/joint_states"].count > 100
        assert episode.topics["/camera/image_raw"].count > 10
        assert episode.topics["/rail/state"].count > 100
