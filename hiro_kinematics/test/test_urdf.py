"""URDF export: its chain reproduces the library's FK; the mimic error is as stated."""

from __future__ import annotations

import math
import subprocess
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from hiro_kinematics.coupling import coupling_angle
from hiro_kinematics.fk import forward_kinematics
from hiro_kinematics.hand_model import rpy_to_matrix
from hiro_kinematics.urdf import hand_to_urdf
from hiro_msgs_py.joints import JOINT_NAMES


def urdf_fk(xml: str, joint_values: dict[str, float], use_mimic: bool) -> dict[str, np.ndarray]:
    """Poses (4x4, in the root link) of every link of a URDF, walking joints from the root."""
    robot = ET.fromstring(xml)
    joints = robot.findall("joint")
    children = {j.find("child").get("link"): j for j in joints}
    values = dict(joint_values)
    if use_mimic:
        for j in joints:
            mimic = j.find("mimic")
            if mimic is not None:
                values[j.get("name")] = float(mimic.get("multiplier")) * values[mimic.get("joint")] + float(
                    mimic.get("offset")
                )
    poses: dict[str, np.ndarray] = {}

    def pose(link: str) -> np.ndarray:
        if link in poses:
            return poses[link]
        if link not in children:
            poses[link] = np.eye(4)
            return poses[link]
        j = children[link]
        origin = j.find("origin")
        t = np.eye(4)
        t[:3, :3] = rpy_to_matrix([float(v) for v in origin.get("rpy").split()])
        t[:3, 3] = [float(v) for v in origin.get("xyz").split()]
        if j.get("type") == "revolute":
            axis = np.array([float(v) for v in j.find("axis").get("xyz").split()])
            assert axis.tolist() == [0.0, 0.0, 1.0]
            a = values[j.get("name")]
            rz = np.eye(4)
            rz[:2, :2] = [[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]]
            t = t @ rz
        poses[link] = pose(j.find("parent").get("link")) @ t
        return poses[link]

    for link in robot.findall("link"):
        pose(link.get("name"))
    return poses


def test_urdf_chain_equals_the_library_with_exact_dip(hand, rng, random_joints) -> None:
    xml, _ = hand_to_urdf(hand)
    for q in random_joints(hand, rng, 10):
        values = dict(zip(JOINT_NAMES, q.tolist(), strict=True))
        for f in hand.fingers:
            if f.coupling is not None:
                values[f"{f.name}_dip"] = float(coupling_angle(f.coupling, values[f"{f.name}_pip"]))
        poses = urdf_fk(xml, values, use_mimic=False)
        fk = forward_kinematics(hand, q)
        for i, f in enumerate(hand.fingers):
            np.testing.assert_allclose(poses[f"{f.name}_tip"][:3, 3], fk.positions[i], atol=1e-8)
            np.testing.assert_allclose(poses[f"{f.name}_tip"][:3, :3], fk.rotations[i], atol=1e-8)


def test_mimic_error_is_within_the_stated_bound(hand, rng, random_joints) -> None:
    xml, fits = hand_to_urdf(hand)
    bound = {fit.finger: fit.max_tip_error for fit in fits}
    assert set(bound) == {"index", "middle", "ring", "little"}
    worst = dict.fromkeys(bound, 0.0)
    for q in random_joints(hand, rng, 200):
        poses = urdf_fk(xml, dict(zip(JOINT_NAMES, q.tolist(), strict=True)), use_mimic=True)
        fk = forward_kinematics(hand, q)
        for i, f in enumerate(hand.fingers):
            err = float(np.linalg.norm(poses[f"{f.name}_tip"][:3, 3] - fk.positions[i]))
            if f.name == "thumb":
                assert err < 1e-8
            else:
                worst[f.name] = max(worst[f.name], err)
    for name, err in worst.items():
        assert err <= bound[name] + 1e-8
        assert err > 0.1 * bound[name]  # the bound is tight, not a blanket number
    for fit in fits:
        assert f"{fit.finger}: multiplier {fit.multiplier:.6f}" in xml
        assert 0.0 < fit.max_angle_error < math.radians(10)


def test_urdf_is_well_formed_with_every_link_and_joint(hand) -> None:
    xml, _ = hand_to_urdf(hand)
    robot = ET.fromstring(xml)
    links = {link.get("name") for link in robot.findall("link")}
    joints = {j.get("name"): j for j in robot.findall("joint")}
    assert "hiro_palm" in links
    for f in hand.fingers:
        assert set(f.link_names) <= links and f"{f.name}_tip" in links
        assert set(f.joint_names) <= set(joints)
    assert set(JOINT_NAMES) <= set(joints)
    assert joints["middle_dip"].find("mimic").get("joint") == "middle_pip"
    for link in robot.findall("link"):
        inertial = link.find("inertial")
        if inertial is not None:
            assert float(inertial.find("mass").get("value")) > 0


@pytest.mark.e2e
def test_installed_export_urdf(tmp_path) -> None:
    from tests.harness import executable_path

    out = tmp_path / "hiro_hand.urdf"
    done = subprocess.run(
        [str(executable_path("hiro_kinematics", "export_urdf")), "--output", str(out)],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    assert "middle: dip = " in done.stderr and "fingertip error <=" in done.stderr
    ET.fromstring(out.read_text())
