"""``tools/real_hand_flow.sh``: the real-hand flow of docs/real_hand.md against ``mcu_emulator``.

Runs the script (its own process group, killed at teardown whatever happens) and checks what it
leaves: a calibration that matches the emulator's potentiometers (the scripted wearer really
moved every joint), a finalised bag of the TEACH episode that reads back with
``hiro_teach.bag_io`` and shows the demonstrated motion, the replay's per-joint tracking error,
the board DISARMED with zero PWM after the driver stopped.  The emulator has no camera, so
``train`` and ``policy`` run on a session of ``hiro_bc.synthetic`` bags (real rosbag2 bags with
camera frames) passed as ``--sim-session``, standing in for bags recorded in the simulator: the
checkpoint must exist and the policy, without a camera, must publish no joint_step.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import signal
import subprocess
from pathlib import Path

import numpy as np
import pytest
import yaml

from hiro_msgs_py.joints import JOINT_NAMES

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "tools" / "real_hand_flow.sh"


@pytest.fixture(scope="module")
def flow(tmp_path_factory):
    from hiro_bc import synthetic

    base = tmp_path_factory.mktemp("real_hand_flow")
    out = base / "flow"
    sim_session = synthetic.write_session(base / "sim_bags", n_episodes=2)
    # The script picks its own domain; give it this test session's (conftest), unique per run.
    env = {**os.environ, "HIRO_FLOW_DOMAIN_ID": os.environ["ROS_DOMAIN_ID"]}
    proc = subprocess.Popen(
        ["bash", str(SCRIPT), "--out", str(out), "--sim-session", str(sim_session)],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        stdin=subprocess.DEVNULL,
        text=True,
        env=env,
        cwd=ROOT,
        start_new_session=True,
    )
    try:
        stdout, _ = proc.communicate(timeout=360)
    finally:
        # the script's trap stops what it started; the group kill covers a script killed mid-way
        for sig in (signal.SIGTERM, signal.SIGKILL):
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, sig)
            with contextlib.suppress(subprocess.TimeoutExpired):
                proc.wait(10)
    assert proc.returncode == 0, f"real_hand_flow.sh failed ({proc.returncode}):\n{stdout}"
    return out, stdout


@pytest.mark.slow
def test_every_step_ran_in_order(flow):
    _, stdout = flow
    steps = [line for line in stdout.splitlines() if line.startswith("==== step")]
    assert [s.split()[2] for s in steps] == [f"{i}:" for i in range(1, 11)], stdout
    assert "set_mode: ok: mode now teach" in stdout
    assert "calibrate: wrote" in stdout
    assert "The emulator has no camera" in stdout  # says why train/policy need other bags


@pytest.mark.slow
def test_train_and_policy_on_bags_with_camera_frames(flow):
    out, stdout = flow
    assert (out / "train" / "best.pt").is_file()
    assert "set_mode: ok: mode now position" in stdout  # POSITION for the policy
    line = next(x for x in stdout.splitlines() if "policy for 4 s without a camera" in x)
    assert "0 joint_step messages" in line and "images_received 0" in line, line


@pytest.mark.slow
def test_calibration_found_the_emulated_potentiometers(flow):
    from hiro_driver.calibration import Calibration, default_calibration_path

    out, _ = flow
    new = Calibration.load(out / "hiro_calibration.yaml")
    ref = Calibration.load(default_calibration_path())
    np.testing.assert_array_equal(new.sign, ref.sign)
    assert np.max(np.abs(new.offset - ref.offset)) <= 5.0  # counts; 1 count RMS noise
    assert np.max(np.abs(new.scale / ref.scale - 1.0)) < 0.05


@pytest.mark.slow
def test_bag_reads_back_with_the_demonstration(flow):
    from hiro_teach import bag_io

    out, _ = flow
    session = out / "hiro_demos" / "emulator_day1"
    bags = bag_io.list_episodes(session)
    assert [b.name for b in bags] == ["episode_0000"]
    with bag_io.open_episode(bags[0]) as ep:
        assert ep.metadata.task == "cup"
        assert ep.metadata.operator == "emulator"
        assert ep.metadata.success == "true"
        assert "hiro_calibration" in ep.metadata.calibration  # the calibrate output, stored
        traj = ep.joint_trajectory()
    assert len(traj) > 200  # ~4 s of a 200 Hz stream, even on a starved machine
    assert traj.position.shape[1] == len(JOINT_NAMES)
    flex = [i for i, n in enumerate(JOINT_NAMES) if not n.endswith("_roll")]
    # the wearer closed every flexion joint to ~70 % of 90 degrees and opened it again
    peak = traj.position[:, flex].max(axis=0)
    assert np.all(peak > 0.8), peak
    assert np.all(np.abs(traj.position[-1, flex]) < 0.3), traj.position[-1]


@pytest.mark.slow
def test_replay_reported_an_error_per_joint(flow):
    out, stdout = flow
    report = yaml.safe_load((out / "tracking.yaml").read_text())
    assert set(report["joints"]) == set(JOINT_NAMES)
    for name, err in report["joints"].items():
        assert math.isfinite(err["rms_deg"]) and math.isfinite(err["max_deg"]), name
        assert err["max_deg"] >= err["rms_deg"] >= 0.0
        # the PID followed the grasp: far from the recorded 60-degree swing at its best lag
        assert err["rms_at_lag_deg"] < 20.0, (name, err)
    assert report["samples"] > 100
    for name in JOINT_NAMES:
        assert any(line.split()[:1] == [name] for line in stdout.splitlines()), name


@pytest.mark.slow
def test_board_ended_disarmed_with_zero_pwm(flow):
    out, _ = flow
    status = json.loads((out / "board_status.json").read_text())
    assert status["mode"] == "DISARMED"
    assert status["last_pwm"] is not None and all(d == 0.0 for d in status["last_pwm"])
