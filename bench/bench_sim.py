"""Benchmark of hiro_sim: physics step rate, real-time factor, camera render time.

    source env.sh && python bench/bench_sim.py [--quick]

Figures (each against a baseline measured in this run, on this machine):
1. physics step rate of the ROS-wrapped simulator (the ``sim`` executable, ``time_mode:=fast``,
   camera off, every stream published at 10 Hz of simulated time, compiled batches of up to
   0.1 s = one publish period) against a bare ``mj_step``
   loop on the same scene doing the same physics; goal >= 80 %.  Two matched pairs:
   a. the hand at rest with its motors off: ``sim`` DISARMED (no commands) against a bare loop
      from the home keyframe with zero controls;
   b. the hand holding its pose under the driver's PID: ``sim`` in POSITION (no commands: the
      watchdog trips and holds) against a bare loop replaying the motor commands the pure core
      gave in that hold (same start state, the same ``data.ctrl`` every step).
   MuJoCo's solver works harder under closed-loop control on noisy readings (about 3 Newton
   iterations per step against 1 at rest; printed), so the hold compared with the resting
   loop (printed too, as c) mixes the physics' own extra work with the wrapper's cost.  The
   pure core (HandSimRunner, one tick per call and compiled batches: the driver's controller
   + potentiometer model + actuation + physics, no ROS) is printed to show where the time
   goes, and, as a design alternative that is *not* the default, the core with a 0.5 ms
   physics step (4 physics steps per 500 Hz control period) against a bare loop at that step.
2. real-time factor with 500 Hz control: ``sim`` in fast mode, POSITION mode holding a target,
   default publishing (joint_states 200 Hz, camera 15 Hz rendered on the camera thread,
   /clock 100 Hz, all in simulated time); goal >= 10x.  Also with the camera rendered inline
   (``camera_thread:=false``) and with the camera off.
3. camera render time at 160 x 320 with the model's visual settings against MuJoCo's defaults
   (shadows 4096, 4x multisampling, 28 x 16 tessellation); goal <= 11 ms.
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import statistics
import subprocess
import sys
import time
from collections.abc import Callable

from bench_report import BenchReport, Figure

from hiro_msgs_py.ros_isolation import isolate

isolate("HIRO_BENCH_DOMAIN_ID")  # loopback discovery, a ROS domain of its own (before any ROS import)
os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from bench_report import fail  # noqa: E402
from sim_baselines import bare_step_rate, replay_step_rate, runner_step_rate, solver_iterations  # noqa: E402

from hiro_msgs_py.launch import stop_process  # noqa: E402
from hiro_msgs_py.node_utils import spin_call  # noqa: E402

DIAGNOSTICS_HZ = 5.0
"""The ``sim`` node's diagnostics rate in the benchmark (wall time): its ``sim_time_s`` is
how the benchmark reads the simulated time."""


def node_rate(
    seconds: float, params: list[str], position: bool, between: Callable[[], None] | None = None, rounds: int = 1
) -> tuple[list[float], float]:
    """Run ``sim`` with ``params``; returns ([simulated s per wall s, one per round], physics
    timestep).  With ``between``, the node is stopped (SIGSTOP) before each round while
    ``between()`` runs in this process (the in-process baselines), then resumed, so that
    baselines and node are measured alternately, each with the CPU to itself, under the same
    (drifting) machine load.

    The simulated time is read from the node's ``/diagnostics`` (``sim_time_s``, published
    at ``DIAGNOSTICS_HZ`` of wall time), not from ``/clock``: a Python subscriber taking
    ``/clock`` at 100 Hz of simulated time (over 1000 messages per wall second here) spends a
    large part of one of the two cores, which the simulator then lacks."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.node import Node

    from hiro_interfaces.srv import SetMode
    from hiro_msgs_py import topics
    from hiro_msgs_py.qos import DIAGNOSTICS_QOS, to_rclpy
    from hiro_sim.simulation import load_model
    from tests.harness import executable_path

    timestep = float(load_model("scene_cup.xml").opt.timestep)
    args = [
        str(executable_path("hiro_sim", "sim")),
        "--ros-args",
        "-p",
        "time_mode:=fast",
        "-p",
        f"diagnostics_rate_hz:={DIAGNOSTICS_HZ}",
    ]
    for p in params:
        args += ["-p", p]
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    context = rclpy.Context()
    rclpy.init(context=context)
    node = Node("bench_sim", context=context)
    from rclpy.executors import SingleThreadedExecutor

    ex = SingleThreadedExecutor(context=context)
    ex.add_node(node)
    samples: list[tuple[float, float]] = []

    def on_diagnostics(m: DiagnosticArray) -> None:
        for status in m.status:
            for kv in status.values:
                if kv.key == "sim_time_s":
                    samples.append((time.perf_counter(), float(kv.value)))

    node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, on_diagnostics, to_rclpy(DIAGNOSTICS_QOS))
    try:
        deadline = time.monotonic() + 30
        while not samples and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        if not samples:
            fail("the sim did not publish /diagnostics within 30 s")
        if position:
            client = node.create_client(SetMode, topics.SET_MODE)
            res = spin_call(ex, client, SetMode.Request(mode=SetMode.Request.MODE_POSITION), 30.0, idempotent=False)
            if not res.success:
                fail(f"set_mode POSITION refused: {res.message}")
        t_end = time.perf_counter() + 1.0  # warm-up
        while time.perf_counter() < t_end:
            ex.spin_once(timeout_sec=0.05)
        rates = []
        for _ in range(rounds):
            if between is not None:
                os.killpg(proc.pid, signal.SIGSTOP)
                try:
                    between()
                finally:
                    os.killpg(proc.pid, signal.SIGCONT)
                t_end = time.perf_counter() + 0.3  # let it resume
                while time.perf_counter() < t_end:
                    ex.spin_once(timeout_sec=0.05)
            start = samples[-1]
            t_end = time.perf_counter() + seconds / rounds
            while time.perf_counter() < t_end:
                ex.spin_once(timeout_sec=0.05)
            end = samples[-1]
            if end[0] <= start[0] or end[1] <= start[1]:
                fail(
                    f"no simulated time measured in a {seconds / rounds:g} s round "
                    f"(diagnostics {start} -> {end}; is the sim running?)"
                )
            rates.append((end[1] - start[1]) / (end[0] - start[0]))
        return rates, timestep
    finally:
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        stop_process(proc)


def render_times(frames: int, default_frames: int) -> tuple[float, float]:
    """Median render time (s) of the model's camera: (model settings, MuJoCo defaults)."""
    from hiro_sim.hand_mjcf import CAMERA_NAME
    from hiro_sim.simulation import model_dir

    text = (model_dir() / "scene_cup.xml").read_text()
    includes = {p.name: p.read_bytes() for p in model_dir().glob("hiro_hand_*.xml")}
    default_text = re.sub(r"<quality [^>]*/>", '<quality shadowsize="4096" offsamples="4" />', text).replace(
        'castshadow="false"', 'castshadow="true"'
    )
    out = []
    for xml, n in ((text, frames), (default_text, default_frames)):
        model = mujoco.MjModel.from_xml_string(xml, includes)
        data = mujoco.MjData(model)
        mujoco.mj_resetDataKeyframe(model, data, 0)
        mujoco.mj_forward(model, data)
        renderer = mujoco.Renderer(model, 160, 320)
        times = []
        for _ in range(n):
            mujoco.mj_step(model, data)
            t0 = time.perf_counter()
            renderer.update_scene(data, camera=CAMERA_NAME)
            renderer.render()
            times.append(time.perf_counter() - t0)
        renderer.close()
        out.append(float(np.median(times)))
    return out[0], out[1]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="short run (~30 s)")
    args = parser.parse_args(argv)
    secs = 3.0 if args.quick else 8.0
    print(
        f"bench_sim ({'quick' if args.quick else 'full'}), ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']}, "
        f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores"
    )

    # Figure 1: each node measured in `rounds` rounds alternating with its baselines (medians).
    rounds = 4 if args.quick else 8
    med = statistics.median
    quiet = [
        "camera_rate_hz:=0.0",
        "publish_rate_hz:=10.0",
        "clock_rate_hz:=10.0",
        "aux_rate_hz:=10.0",
        "fast_batch_max_s:=0.1",
    ]

    # a. at rest, motors off: the node DISARMED against the bare loop from the keyframe.
    rest_bares: list[float] = []
    rates, dt = node_rate(
        secs, quiet, position=False, between=lambda: rest_bares.append(bare_step_rate(secs / rounds)), rounds=rounds
    )
    rest_nodes = [r / dt for r in rates]
    rest_ratio = med(n / b for n, b in zip(rest_nodes, rest_bares, strict=True))

    # b. holding under the PID: the node in POSITION against the replay of such a hold.
    bares: list[float] = []
    cores: list[float] = []
    replays: list[float] = []
    batched: list[float] = []

    def baselines() -> None:  # the replay last: next to the node's round
        cores.append(runner_step_rate(secs / rounds))
        batched.append(runner_step_rate(secs / rounds, batched=True))
        bares.append(bare_step_rate(secs / rounds))
        replays.append(replay_step_rate(secs / rounds))

    rates, dt = node_rate(secs, quiet, position=True, between=baselines, rounds=rounds)
    wrappeds = [r / dt for r in rates]
    replay, core, wrapped = med(replays), med(cores), med(wrappeds)

    def ratio(xs: list[float], ys: list[float]) -> float:
        return med(x / y for x, y in zip(xs, ys, strict=True))

    niter_rest, niter_held = solver_iterations()
    fine = 0.0005
    bare_fine = bare_step_rate(secs / 2, fine)
    core_fine = runner_step_rate(secs / 2, fine)
    print(
        f"1. physics step rate (scene_cup, {dt * 1e3:g} ms steps, 500 Hz control = 1 step/tick; "
        f"camera off, streams at 10 Hz, fast_batch_max_s 0.1; medians of {rounds} rounds "
        f"alternating with the baselines)"
    )
    print(f"   a. hand at rest, motors off (DISARMED, no commands; {niter_rest:.2f} Newton iterations per step)")
    print(f"      bare mj_step loop from the keyframe: {med(rest_bares):9.0f} steps/s  (baseline)")
    print(
        f"      ROS-wrapped `sim` node, DISARMED:    {med(rest_nodes):9.0f} steps/s  = "
        f"{rest_ratio:6.1%} of that bare loop (goal >= 80 %)"
    )
    print(f"   b. hand holding its pose under the PID (POSITION; {niter_held:.2f} Newton iterations per step)")
    print(f"      bare mj_step loop replaying the hold's motor commands: {replay:9.0f} steps/s  (baseline)")
    print(
        f"      pure core (controller+sensors):      {core:9.0f} steps/s  = "
        f"{ratio(cores, replays):6.1%} of it ({(1 / core - 1 / replay) * 1e6:.0f} us of "
        f"control code per tick)"
    )
    print(
        f"      pure core, compiled batches:         {med(batched):9.0f} steps/s  = "
        f"{ratio(batched, replays):6.1%} of it (HandSimRunner.run_ticks)"
    )
    print(
        f"      ROS-wrapped `sim` node, POSITION:    {wrapped:9.0f} steps/s  = "
        f"{ratio(wrappeds, replays):6.1%} of that bare loop (goal >= 80 %), "
        f"{ratio(wrappeds, batched):6.1%} of the compiled core"
    )
    print(
        f"   c. what control costs MuJoCo: the replay = {ratio(replays, bares):6.1%} of the bare "
        f"loop at rest ({med(bares):.0f} steps/s in these rounds); the node in POSITION = "
        f"{ratio(wrappeds, bares):6.1%} of the bare loop at rest (physics and wrapper together)"
    )
    print(
        "   per round a, bare / node: "
        + "; ".join(f"{b:.0f} / {n:.0f}" for b, n in zip(rest_bares, rest_nodes, strict=True))
    )
    print(
        "   per round b, replay / core / batched / node / bare at rest: "
        + "; ".join(
            f"{r:.0f} / {c:.0f} / {k:.0f} / {w:.0f} / {b:.0f}"
            for r, c, k, w, b in zip(replays, cores, batched, wrappeds, bares, strict=True)
        )
    )
    print(
        f"   design alternative (not the default): {fine * 1e3:g} ms physics, "
        f"{round(0.002 / fine)} steps per control period"
    )
    print(f"      bare mj_step loop:                   {bare_fine:9.0f} steps/s  (baseline)")
    print(
        f"      pure core:                           {core_fine:9.0f} steps/s  = {core_fine / bare_fine:6.1%} of bare"
    )

    (rtf,), _ = node_rate(secs, [], position=True)
    (rtf_inline,), _ = node_rate(secs, ["camera_thread:=false"], position=True)
    (rtf_nocam,), _ = node_rate(secs, ["camera_rate_hz:=0.0"], position=True)
    print("2. real-time factor, `sim` fast mode, POSITION, 500 Hz control")
    print(
        f"   default publishing + camera 15 Hz: {rtf:6.2f}x real time (goal >= 10x); "
        f"bare-physics bound {replay * dt:6.1f}x (the replayed hold) -> "
        f"{rtf / (replay * dt):6.1%} of it"
    )
    print(f"   camera rendered inline:            {rtf_inline:6.2f}x real time")
    print(f"   camera off:                        {rtf_nocam:6.2f}x real time")

    ours, default = render_times(60 if args.quick else 150, 20 if args.quick else 40)
    print("3. camera render 160 x 320 (median)")
    print(f"   MuJoCo default visuals:  {default * 1e3:7.2f} ms  (baseline)")
    print(f"   model's visual settings: {ours * 1e3:7.2f} ms  = {ours / default:6.1%} of baseline (goal <= 11 ms)")
    print(f"load average at the end {os.getloadavg()[0]:.2f}")

    report = BenchReport(
        "bench_sim", "python bench/bench_sim.py" + (" --quick" if args.quick else ""), quick=args.quick
    )
    bare_rest = "bare mj_step loop from the keyframe, motors off (same scene, same rounds)"
    bare_hold = "bare mj_step loop replaying the hold's motor commands (same rounds)"
    report.add(
        Figure(
            "sim node DISARMED / bare loop at rest",
            float(rest_ratio),
            "ratio",
            ">= 0.80",
            bool(rest_ratio >= 0.8),
            bare_rest,
            float(med(rest_bares)),
            f"node {med(rest_nodes):.0f} steps/s; medians of {rounds} rounds",
        )
    )
    hold_ratio = float(ratio(wrappeds, replays))
    report.add(
        Figure(
            "sim node POSITION / bare replay of the hold",
            hold_ratio,
            "ratio",
            ">= 0.80",
            bool(hold_ratio >= 0.8),
            bare_hold,
            float(replay),
            f"node {wrapped:.0f} steps/s; medians of {rounds} rounds",
        )
    )
    report.add(
        Figure(
            "pure core, one tick per call / bare replay",
            float(ratio(cores, replays)),
            "ratio",
            baseline=bare_hold,
            baseline_value=float(replay),
            note=f"core {core:.0f} steps/s",
        )
    )
    report.add(
        Figure(
            "pure core, compiled batches / bare replay",
            float(ratio(batched, replays)),
            "ratio",
            baseline=bare_hold,
            baseline_value=float(replay),
            note=f"batches {med(batched):.0f} steps/s",
        )
    )
    report.add(
        Figure(
            "real-time factor, fast mode, default publishing + camera 15 Hz",
            float(rtf),
            "x real time",
            ">= 10",
            bool(rtf >= 10.0),
            "bare-physics bound (replayed hold x time step)",
            float(replay * dt),
        )
    )
    report.add(Figure("real-time factor, camera rendered inline", float(rtf_inline), "x real time"))
    report.add(Figure("real-time factor, camera off", float(rtf_nocam), "x real time"))
    report.add(
        Figure(
            "camera render 160 x 320, model's visual settings",
            float(ours * 1e3),
            "ms",
            "<= 11",
            bool(ours * 1e3 <= 11.0),
            "MuJoCo default visuals (same camera, same run)",
            float(default * 1e3),
        )
    )
    report.write()
    return 0


if __name__ == "__main__":
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
    sys.exit(main())
