"""A scripted cup grasp through the driver's controller (pure; used by tests and the bench).

The paper's approach: the hand starts ``APPROACH_HEIGHT_M`` above the object, the rail lowers
it beside the mug, the fingers close (the cup task's grasp, ``hiro_sim.tasks.hook``: the
fingers hook the handle, MCP slightly flexed, PIP curled, the coupled DIP too, and the thumb
closes on it from the wrist side and is held where it stopped), then the rail lifts and holds.
"""

from __future__ import annotations

import numpy as np

from hiro_driver.controller import Mode
from hiro_msgs_py.joints import FINGER_JOINT_TYPES, FINGERS_WITH_DIP, JOINT_INDEX
from hiro_sim.sim_runner import HandSimRunner
from hiro_sim.success import DetectorStatus
from hiro_sim.tasks import task_spec

GRASP_GAP_M = task_spec("cup").timing.grasp_gap_m
"""Rail position for the grasp: the cup task's (the open hand's lowest point 20 mm above the
table)."""

HOOK_PITCH_RAD = float(task_spec("cup").synergy.close[JOINT_INDEX["index_mcp_pitch"]])
"""MCP pitch of the hook (the cup task's)."""


def hook_targets(runner: HandSimRunner, pitch: float = HOOK_PITCH_RAD) -> np.ndarray:
    """``(15,)`` targets: the cup task's grasp (``synergy.close``) with the four fingers' MCP
    pitch at ``pitch`` (rad), clipped into the controller's limits."""
    lim = runner.controller.limits
    targets = task_spec("cup").synergy.close.copy()
    for finger in FINGERS_WITH_DIP:
        targets[JOINT_INDEX[f"{finger}_mcp_pitch"]] = pitch
    return np.clip(targets, lim.lower, lim.upper)


def scripted_cup_grasp(
    runner: HandSimRunner,
    *,
    lift_m: float = 0.06,
    hold_s: float = 2.5,
    gap: float = GRASP_GAP_M,
    pitch: float = HOOK_PITCH_RAD,
) -> tuple[DetectorStatus, float]:
    """Run the grasp on the current episode; returns the detector's final status and the
    cup's final height above its resting height (m)."""
    sim = runner.sim
    rest_z = float(sim.object_pose()[0][2])
    runner.set_mode(Mode.POSITION)
    start = sim.rail_state().position
    sim.set_rail_target(gap)
    runner.run_for(abs(start - gap) / sim.rail_max_speed + 0.5)
    targets = hook_targets(runner, pitch)
    runner.controller.set_joint_targets(targets, sim.time)
    runner.run_for(1.0)
    # the thumb stops on the mug short of its closing target; held there, not pushed on at the
    # motors' stall torque (which pries the handle out of the hook over the hold)
    thumb = [JOINT_INDEX[f"thumb_{joint}"] for joint in FINGER_JOINT_TYPES]
    lim = runner.controller.limits
    targets[thumb] = np.clip(runner.measured[thumb], lim.lower[thumb], lim.upper[thumb])
    runner.controller.set_joint_targets(targets, sim.time)
    sim.set_rail_target(gap + lift_m)
    runner.run_for(lift_m / sim.rail_max_speed + hold_s)
    return sim.task_status(), float(sim.object_pose()[0][2]) - rest_z
