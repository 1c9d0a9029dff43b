"""What the ``sim`` node reports in ``/diagnostics`` (pure: no ROS)."""

from __future__ import annotations

import math
import statistics
from collections.abc import Mapping, Sequence

from diagnostic_msgs.msg import DiagnosticStatus

from hiro_sim.sim_runner import HandSimRunner
from hiro_sim.simulation import Simulation


def sim_diagnostics(
    sim: Simulation,
    runner: HandSimRunner,
    time_mode: str,
    *,
    real_time_factor: float,
    counts: Mapping[str, int],
    render_s: Sequence[float],
    lockstep: Mapping[str, int] | None = None,
) -> tuple[bytes, str, dict[str, object]]:
    """``(level, message, values)`` of the simulator's diagnostic status: the task, the
    controller's mode, watchdog and rejections, timing, ``counts`` (messages published) and,
    in lockstep, the frame counters."""
    ctrl = runner.controller
    render_p50_ms = statistics.median(render_s) * 1e3 if render_s else math.nan
    warnings = sim.warnings()
    status = sim.task_status()
    values: dict[str, object] = {
        "task": sim.task.name,
        "seed": sim.seed,
        "mode": ctrl.mode.name,
        "mode_reason": ctrl.mode_reason,
        "time_mode": time_mode,
        "sim_time_s": round(sim.time, 4),
        "real_time_factor": round(real_time_factor, 3),
        "control_ticks": runner.ticks,
        **counts,
        "render_p50_ms": round(render_p50_ms, 3),
        "task_success": status.success,
        "task_detail": status.detail,
        "watchdog_trips": ctrl.watchdog_trips,
        "watchdog_active": ctrl.watchdog_active,
        "commands_rejected": sum(ctrl.rejected.values()),
        "mujoco_warnings": ",".join(f"{k}={v}" for k, v in warnings.items()) or "none",
        **(lockstep or {}),
    }
    for reason, n in sorted(ctrl.rejected.items()):
        values[f"rejected_{reason}"] = n
    if warnings:
        return DiagnosticStatus.WARN, f"MuJoCo warnings: {warnings}", values
    return DiagnosticStatus.OK, f"simulating, {ctrl.mode.name}", values
