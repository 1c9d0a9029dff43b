"""End-to-end: the installed ``sim`` executable as a separate process, over real DDS."""

from __future__ import annotations

from collections.abc import Callable

import pytest

pytestmark = pytest.mark.e2e


def test_sim_node_interface_in_stepped_mode(start_exe, ros_node) -> None:
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseStamped
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import CameraInfo, Image, JointState
    from std_msgs.msg import Float64, UInt32

    from hiro_interfaces.srv import GetTaskStatus, SelectTask, SetMode
    from hiro_msgs_py import topics
    from hiro_msgs_py.conversions import image_to_array, joint_positions
    from hiro_msgs_py.joints import JOINT_INDEX
    from hiro_msgs_py.qos import COMMAND_QOS, IMAGE_QOS, STATE_QOS, to_rclpy
    from hiro_msgs_py.tasks import CAMERA_HEIGHT_PX, CAMERA_WIDTH_PX

    start_exe(
        "hiro_sim",
        "sim",
        ["--ros-args", "-p", "time_mode:=stepped", "-p", "task:=cup", "-p", "camera_rate_hz:=30.0"],
        ready=r"sim ready",
    )
    node = ros_node.node
    got: dict[str, list] = {k: [] for k in ("clock", "state", "image", "info", "rail", "pose", "diag")}
    sub = node.create_subscription
    sub(Clock, topics.CLOCK, got["clock"].append, 10)
    sub(JointState, topics.JOINT_STATES, got["state"].append, to_rclpy(STATE_QOS))
    sub(Image, topics.CAMERA_IMAGE, got["image"].append, to_rclpy(IMAGE_QOS))
    sub(CameraInfo, topics.CAMERA_INFO, got["info"].append, to_rclpy(IMAGE_QOS))
    sub(JointState, topics.RAIL_STATE, got["rail"].append, to_rclpy(STATE_QOS))
    sub(PoseStamped, topics.TASK_OBJECT_POSE, got["pose"].append, to_rclpy(STATE_QOS))
    sub(DiagnosticArray, topics.DIAGNOSTICS, got["diag"].append, 10)
    step_pub = node.create_publisher(UInt32, "sim/step", to_rclpy(COMMAND_QOS))
    rail_pub = node.create_publisher(Float64, topics.RAIL_COMMAND, to_rclpy(COMMAND_QOS))
    wearer_pub = node.create_publisher(JointState, topics.WEARER_TARGETS, to_rclpy(COMMAND_QOS))
    set_mode = node.create_client(SetMode, topics.SET_MODE)
    select = node.create_client(SelectTask, topics.SELECT_TASK)
    status = node.create_client(GetTaskStatus, topics.TASK_STATUS)
    assert ros_node.spin_until(lambda: step_pub.get_subscription_count() > 0, 10.0)

    def clock_s() -> float:
        c = got["clock"][-1].clock
        return c.sec + c.nanosec * 1e-9

    def stamp_s(msgs: list) -> float:
        return msgs[-1].header.stamp.sec + msgs[-1].header.stamp.nanosec * 1e-9 if msgs else -1.0

    # /clock keeps 10 samples, the state topics 400: after a fast burst of steps /clock is
    # current while rail/state and joint_states are still being delivered, so wait for the
    # readings of the last step before checking them.

    def advance(ticks: int) -> None:
        """Step ``ticks`` control periods; wait until /clock, joint_states and rail/state reach them."""
        target = clock_s() + ticks * 0.002
        step_pub.publish(UInt32(data=ticks))
        assert ros_node.spin_until(lambda: clock_s() >= target - 1e-6, 20.0)
        assert ros_node.spin_until(
            lambda: stamp_s(got["state"]) >= target - 0.01 and stamp_s(got["rail"]) >= target - 0.03, 10.0
        )

    def advance_until(taken: Callable[[], bool], what: str) -> None:
        """Step 20 ms at a time until the node shows it has taken ``what`` (a command on another
        topic than sim/step: the two arrive in no fixed order)."""
        for _ in range(100):
            advance(10)
            if taken():
                return
        pytest.fail(f"the sim never acted on {what}")

    # stepped: nothing moves until asked; 250 control periods = 0.5 s simulated.  The node is
    # up and matched (a service answered) before the check that it published nothing.
    assert ros_node.spin_until(lambda: node.count_publishers(topics.JOINT_STATES) > 0, 10.0)
    assert ros_node.call(status, GetTaskStatus.Request()).success
    assert not got["state"]
    step_pub.publish(UInt32(data=250))
    assert ros_node.spin_until(lambda: got["clock"] and clock_s() >= 0.5 - 1e-6, 10.0)
    assert ros_node.spin_until(lambda: len(got["image"]) >= 10, 10.0)
    image = image_to_array(got["image"][-1])
    assert image.shape == (CAMERA_HEIGHT_PX, CAMERA_WIDTH_PX, 3)
    assert got["image"][-1].encoding == "rgb8" and got["info"][-1].k[0] > 0
    assert got["pose"][-1].header.frame_id == topics.WORLD_FRAME
    assert list(got["rail"][-1].name) == [topics.RAIL_JOINT_NAME]
    assert len(got["state"][-1].name) == 15
    # The fixed-rate streams (logged inside the compiled batches): one message per due time
    # n / rate, stamped with the first control tick (every 2 ms, from 2 ms) at or after it:
    # joint_states at 200 Hz of simulated time (every 2 or 3 ticks), rail/state and the object
    # pose at 50 Hz.
    assert ros_node.spin_until(lambda: stamp_s(got["state"]) >= 0.5 - 1e-6, 10.0)
    assert ros_node.spin_until(lambda: stamp_s(got["pose"]) >= 0.5 - 0.02 - 1e-6, 10.0)
    for key, rate in (("state", 200), ("rail", 50), ("pose", 50)):
        stamps = [round((m.header.stamp.sec + m.header.stamp.nanosec * 1e-9) * 1e6) for m in got[key]]
        expected = [max(2000, -(-(10**6 * n // rate) // 2000) * 2000) for n in range(rate)]
        assert stamps == [t for t in expected if t <= 500_000], key

    # the rail follows rail/command at its speed
    rail0 = got["rail"][-1].position[0]
    assert abs(rail0 - 0.10) > 0.02, rail0
    rail_pub.publish(Float64(data=0.10))
    advance_until(lambda: abs(got["rail"][-1].position[0] - rail0) > 1e-4, "rail/command")
    advance(1000)  # 2 s
    assert abs(got["rail"][-1].position[0] - 0.10) < 0.003

    # TEACH: the wearer's targets move the fingers
    assert ros_node.call(set_mode, SetMode.Request(mode=SetMode.Request.MODE_TEACH)).success
    pip0 = joint_positions(got["state"][-1])[JOINT_INDEX["index_pip"]]
    wearer_pub.publish(JointState(name=["index_pip"], position=[0.8]))
    advance_until(
        lambda: joint_positions(got["state"][-1])[JOINT_INDEX["index_pip"]] - pip0 > 0.01, "wearer/joint_targets"
    )
    advance(300)
    q = joint_positions(got["state"][-1])
    assert abs(q[JOINT_INDEX["index_pip"]] - 0.8) < 0.05, q

    # tasks: select + reset, status, and a clear refusal of an unknown task
    response = ros_node.call(select, SelectTask.Request(task="faucet", seed=5))
    assert response.success, response.message
    st = ros_node.call(status, GetTaskStatus.Request())
    assert st.success and st.task == "faucet" and not st.task_success and "handle" in st.detail
    bad = ros_node.call(select, SelectTask.Request(task="juggling", seed=1))
    assert not bad.success and "unknown task" in bad.message
    assert ros_node.call(status, GetTaskStatus.Request()).task == "faucet"

    assert ros_node.spin_until(lambda: bool(got["diag"]), 5.0)
    assert got["diag"][-1].status[0].name.startswith("sim")


def test_a_failing_stepping_thread_stops_the_node_with_its_error(ros_context, monkeypatch) -> None:
    """In-process: the stepping thread's exception is raised out of the executor's spin (the
    process would exit with it), and a service call made afterwards fails at once."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from hiro_sim.errors import SimError
    from hiro_sim.sim_node import SimNode
    from hiro_sim.sim_runner import HandSimRunner
    from hiro_sim.stepping import InboxClosed

    real_run_ticks = HandSimRunner.run_ticks
    calls = []

    def failing(self, n_max, *args):  # the warm-up (n_max 0) and a few batches work
        calls.append(n_max)
        if n_max > 0 and len(calls) > 20:
            raise SimError("MuJoCo reset the simulation inside a batch (test)")
        return real_run_ticks(self, n_max, *args)

    monkeypatch.setattr(HandSimRunner, "run_ticks", failing)
    node = SimNode(
        context=ros_context,
        parameter_overrides=[Parameter("time_mode", value="fast"), Parameter("camera_rate_hz", value=0.0)],
    )
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    try:
        with pytest.raises(SimError, match="inside a batch"):
            for _ in range(200):
                executor.spin_once(timeout_sec=0.05)
        assert not node._stepper.is_alive()
        with pytest.raises(InboxClosed):
            node._inbox.call(lambda: None)
    finally:
        executor.shutdown()
        node.destroy_node()
