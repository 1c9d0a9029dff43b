"""Proves the test harness end to end: an installed executable started with ``start_exe`` as
a separate process, found over real DDS by the ``ros_node`` fixture, answers a service call,
and is stopped at teardown."""

from __future__ import annotations

import numpy as np
import pytest

from hiro_interfaces.srv import ForwardKinematics
from hiro_msgs_py import topics
from hiro_msgs_py.conversions import arrays_to_joint_state


@pytest.mark.e2e
def test_start_exe_and_call_a_service(start_exe, ros_node) -> None:
    from hiro_kinematics.fk import forward_kinematics
    from hiro_kinematics.hand_model import load_hand_model

    proc = start_exe("hiro_kinematics", "fk_server", ready=r"fk_server ready")
    assert proc.popen.poll() is None
    client = ros_node.node.create_client(ForwardKinematics, topics.FORWARD_KINEMATICS)
    q = np.full(15, 0.25)
    resp = ros_node.call(client, ForwardKinematics.Request(joint_state=arrays_to_joint_state(q)))
    assert resp.success, resp.message
    expected = forward_kinematics(load_hand_model(), q).positions
    got = np.array([[p.position.x, p.position.y, p.position.z] for p in resp.fingertip_poses])
    np.testing.assert_allclose(got, expected, atol=1e-12)
    proc.stop()
    assert proc.popen.poll() is not None  # stopped (teardown would stop it too)
