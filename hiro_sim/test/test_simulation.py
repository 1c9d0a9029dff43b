"""The physics core: reset, randomisation, rail, glove, camera, runner."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hiro_driver.controller import Mode
from hiro_driver.errors import CommandRejected
from hiro_msgs_py.joints import JOINT_INDEX
from hiro_msgs_py.tasks import APPROACH_HEIGHT_M, BC_TASKS, CAMERA_HEIGHT_PX, CAMERA_WIDTH_PX
from hiro_sim.errors import SimConfigError, TaskError
from hiro_sim.objects import sample_pose
from hiro_sim.scripted_grasp import scripted_cup_grasp
from hiro_sim.sim_runner import HandSimRunner
from hiro_sim.simulation import Simulation
from hiro_sim.tasks import TASKS


def test_every_bc_task_has_a_scene() -> None:
    assert set(BC_TASKS) <= set(TASKS)


def test_same_seed_same_pose_other_seed_other_pose() -> None:
    sim = Simulation("foam_grasp", 5)
    p1 = sim.object_pose()[0]
    sim.reset(seed=5)
    np.testing.assert_array_equal(sim.object_pose()[0], p1)
    sim.reset(seed=6)
    assert not np.allclose(sim.object_pose()[0], p1)
    assert sample_pose(TASKS["cup"].obj, 9) == sample_pose(TASKS["cup"].obj, 9)


def test_hand_starts_approach_height_above_the_object() -> None:
    sim = Simulation("wire_ball", 1)
    assert sim.rail_state().position == pytest.approx(TASKS["wire_ball"].obj.height + APPROACH_HEIGHT_M)


def test_unknown_task_is_a_clear_error() -> None:
    sim = Simulation("cup", 1)
    with pytest.raises(TaskError, match="unknown task 'mug'"):
        sim.reset("mug", 1)
    assert sim.task.name == "cup"  # nothing lost


def test_time_never_runs_backwards_across_resets() -> None:
    sim = Simulation("cup", 1)
    sim.step(np.zeros(15), 50)
    t = sim.time
    sim.reset("faucet", 2)
    assert sim.time == pytest.approx(t)
    sim.reset(seed=3)
    assert sim.time == pytest.approx(t)


def test_rail_moves_at_its_speed_and_rejects_out_of_travel() -> None:
    sim = Simulation("cup", 1, rail_max_speed=0.05)
    start = sim.rail_state().position
    sim.set_rail_target(start - 0.05)
    sim.step(np.zeros(15), int(0.5 / sim.timestep))
    assert sim.rail_state().position == pytest.approx(start - 0.025, abs=2e-3)
    sim.step(np.zeros(15), int(1.0 / sim.timestep))
    assert sim.rail_state().position == pytest.approx(start - 0.05, abs=2e-3)
    with pytest.raises(SimConfigError, match="rail target"):
        sim.set_rail_target(0.5)


def test_camera_renders_the_paper_size() -> None:
    sim = Simulation("cup", 1)
    image = sim.render()
    assert image.shape == (CAMERA_HEIGHT_PX, CAMERA_WIDTH_PX, 3) and image.dtype == np.uint8
    assert image.std() > 5  # not a blank frame


def test_teach_glove_moves_fingers_and_motors_stay_passive() -> None:
    runner = HandSimRunner(Simulation("cup", 1))
    runner.set_mode(Mode.TEACH)
    target = np.full(15, np.nan)
    target[JOINT_INDEX["index_pip"]] = 1.0
    target[JOINT_INDEX["middle_mcp_pitch"]] = 0.8
    runner.set_wearer_targets(target)
    runner.run_for(0.5)
    q = runner.sim.joint_positions()
    assert q[JOINT_INDEX["index_pip"]] == pytest.approx(1.0, abs=0.05)
    assert q[JOINT_INDEX["middle_mcp_pitch"]] == pytest.approx(0.8, abs=0.05)
    assert q[JOINT_INDEX["ring_pip"]] == pytest.approx(0.0, abs=0.02)
    assert np.all(runner.last_duties == 0)
    # glove off: the springs back-drive the motors against their back-EMF, first order with
    # tau = damping / stiffness (hand.yaml actuation: ~24 s at a PIP), as the emulator's plant
    from hiro_kinematics.actuator_params import load_actuator_params

    act = load_actuator_params()
    tau = act.motor.damping * act.transmission.ratio("pip") ** 2 / act.return_spring_stiffness
    q0 = runner.sim.joint_positions()[JOINT_INDEX["index_pip"]]
    runner.set_mode(Mode.DISARMED)
    runner.run_for(1.5)
    q1 = runner.sim.joint_positions()[JOINT_INDEX["index_pip"]]
    assert q1 < q0 and q1 == pytest.approx(q0 * math.exp(-1.5 / tau), abs=0.02), (q0, q1, tau)


def test_step_response_matches_the_emulator_plant() -> None:
    """The same controller on the emulator's HandPlant and on MuJoCo: same trajectory."""
    from hiro_driver.controller import ControllerConfig, HandController
    from hiro_driver.limits import default_limits
    from hiro_driver.plant import HandPlant

    joints = [JOINT_INDEX["ring_pip"], JOINT_INDEX["index_mcp_pitch"], JOINT_INDEX["thumb_pip"]]
    goal = [0.6, 0.8, 0.5]

    def command(ctrl, now):
        targets = ctrl.targets.copy()
        targets[joints] = goal
        ctrl.set_joint_targets(targets, now)

    plant, ctrl, t = HandPlant(), HandController(ControllerConfig(), default_limits()), 0.0
    ctrl.set_mode(Mode.POSITION, t, plant.q)
    command(ctrl, t)
    runner = HandSimRunner(Simulation("cup", 1), noise_counts=0.0)
    runner.set_mode(Mode.POSITION)
    command(runner.controller, runner.sim.time)
    dt = runner.control_period
    worst = 0.0
    for k in range(int(2.0 / dt)):
        if k % 5 == 0:
            ctrl.set_joint_targets(ctrl.targets, t)
            runner.controller.set_joint_targets(runner.controller.targets, runner.sim.time)
        plant.step(ctrl.update(t, plant.q), dt)
        t += dt
        runner.tick()
        worst = max(worst, float(np.abs(runner.sim.joint_positions()[joints] - plant.q[joints]).max()))
    assert worst < math.radians(1.0), f"worst trajectory difference {math.degrees(worst):.2f} deg"
    assert plant.q[joints[0]] > 0.5  # and it did move


def test_commands_in_the_wrong_mode_are_rejected_like_the_driver() -> None:
    runner = HandSimRunner(Simulation("cup", 1))
    with pytest.raises(CommandRejected):
        runner.controller.set_pwm(np.zeros(15), runner.sim.time)


@pytest.mark.parametrize("seed", [2, 3, 4])
def test_scripted_cup_grasp_lifts_and_holds_the_cup(seed: int) -> None:
    runner = HandSimRunner(Simulation("cup", seed))
    status, lift = scripted_cup_grasp(runner)
    assert status.success, status.detail
    assert lift > 0.02
    assert runner.sim.warnings() == {}
