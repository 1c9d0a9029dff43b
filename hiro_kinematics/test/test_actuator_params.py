"""The hand description's ``actuation`` section: values, derived joint figures, refusals."""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from hiro_kinematics.actuator_params import actuator_params_from_dict, load_actuator_params
from hiro_kinematics.errors import HandModelError
from hiro_kinematics.hand_model import default_hand_path
from hiro_msgs_py.joints import JOINT_INDEX

RAW: dict[str, Any] = yaml.safe_load(default_hand_path().read_text())


def test_values_and_the_joint_figures_they_give() -> None:
    a = load_actuator_params()
    assert a.motor.rated_torque == 0.784  # the paper's
    assert a.motor.stall_torque == pytest.approx(3 * 0.784)
    assert a.motor.no_load_speed == pytest.approx(40.0 * 2 * math.pi / 60)
    assert a.motor.damping == pytest.approx(a.motor.stall_torque / a.motor.no_load_speed)
    assert a.transmission.ratio("pip") == 1.0  # paper Fig. 4(a): 1:1
    stall, rated, speed = a.joint_stall_torque(), a.joint_rated_torque(), a.joint_no_load_speed()
    # two wires at ratio 0.5 on MCP pitch: one motor's torque at twice its speed
    pitch, pip = JOINT_INDEX["middle_mcp_pitch"], JOINT_INDEX["middle_pip"]
    assert rated[pitch] == pytest.approx(0.784) and rated[pip] == pytest.approx(0.784)
    assert speed[pitch] == pytest.approx(2 * a.motor.no_load_speed) and speed[pip] == pytest.approx(
        a.motor.no_load_speed
    )
    # the paper's 15 N and 1500 g both equal one motor's rated torque over the 53.5 mm finger
    assert rated[pitch] / 0.0535 == pytest.approx(15.0, rel=0.03)
    assert stall.shape == (15,) and not stall.flags.writeable
    np.testing.assert_allclose(a.spring_duty_per_rad() * stall, a.return_spring_stiffness)


def _with(path: tuple[str, ...], value: object) -> dict[str, Any]:
    data = copy.deepcopy(RAW)
    node = data
    for key in path[:-1]:
        node = node[key]
    if value is _DELETE:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return data


_DELETE = object()


@pytest.mark.parametrize(
    ("path", "value", "message"),
    [
        (
            ("actuation", "transmission", "spool_radius"),
            0.0,
            "actuation.transmission.spool_radius: must be finite and > 0 (the transmission ratio",
        ),
        (("actuation", "transmission", "pip_pulley_radius"), -0.005, "actuation.transmission.pip_pulley_radius"),
        (("actuation", "transmission", "mcp_roll_lever"), float("nan"), "actuation.transmission.mcp_roll_lever"),
        (("actuation", "motor", "rated_torque"), 0.0, "actuation.motor.rated_torque: must be finite and > 0"),
        (("actuation", "motor", "stall_torque"), 0.5, "actuation.motor.stall_torque: must be >= rated_torque"),
        (("actuation", "motor", "no_load_speed_rpm"), -40, "actuation.motor.no_load_speed_rpm"),
        (("actuation", "motor", "time_constant"), "fast", "actuation.motor.time_constant: must be a number"),
        (("actuation", "motor", "deadband"), 1.0, "actuation.motor.deadband: must be a duty in [0, 1)"),
        (("actuation", "motor", "stall_torque"), _DELETE, "actuation.motor.stall_torque: missing"),
        (("actuation", "transmission"), _DELETE, "actuation.transmission: missing"),
        (("actuation", "return_spring_stiffness"), -1.0, "actuation.return_spring_stiffness: must be finite and >= 0"),
    ],
)
def test_inconsistent_actuation_is_refused_with_key_and_reason(
    path: tuple[str, ...], value: object, message: str
) -> None:
    with pytest.raises(
        HandModelError, match="^hand.yaml: " + message.replace("(", r"\(").replace("[", r"\[").replace(")", r"\)")
    ):
        actuator_params_from_dict(_with(path, value), source="hand.yaml")


def test_a_file_without_actuation_is_refused(tmp_path: Path) -> None:
    data = copy.deepcopy(RAW)
    del data["actuation"]
    path = tmp_path / "hand.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(HandModelError, match="actuation: missing"):
        load_actuator_params(path)
    with pytest.raises(HandModelError, match="cannot read"):
        load_actuator_params(tmp_path / "absent.yaml")
