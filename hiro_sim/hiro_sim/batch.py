"""Many control ticks in one compiled call (numba; pure, no ROS).

The kernel is ``hiro_driver.kernels.sim_ticks`` (in the driver's kernel file, beside the
``hand_tick`` it calls, because numba's disk cache of a function is invalidated only when its
own file changes); this module finds MuJoCo's C ``mj_step`` for it. ``sim_ticks`` loops,
entirely compiled: the driver's fused control kernel (``hiro_driver.kernels.hand_tick``:
sensors, calibration, PID, motor mixing into ``data.ctrl``), the rail's move toward its goal
(``Simulation.advance``'s arithmetic), MuJoCo's C ``mj_step`` called by address on the
``MjModel``/``MjData`` addresses, and the success detector's observation (object position,
quaternion, hinge angle) logged at its sample times for Python to feed to the detector
afterwards. Per tick it does exactly what ``HandSimRunner.tick`` does one call at a time, in
the same order and with the same float expressions, so the trajectory is bit-identical
(``hiro_sim/test/test_batch.py``).

It stops (returns) where Python must act: at the watchdog deadline (before the tick whose
``plan`` would trip it), after the tick that reaches a caller's stop time (publishing, the
keep-alive of ``run_for``, the end of a run), when the observation log is full, or after
``n_max`` ticks.

The function is passed as an address (an integer argument, called through a small numba
intrinsic), not as a ctypes object, so numba can cache the compiled loop on disk like the
other kernels (a ctypes global would make it uncacheable, ~2-3 s of compiling per process).
"""

from __future__ import annotations

import ctypes
import os

import mujoco
from hiro_driver.kernels import OBS_COLUMNS, OBS_HINGE, OBS_POS, OBS_QUAT, OBS_TIME, sim_ticks

__all__ = ["MJ_STEP_ADDRESS", "OBS_COLUMNS", "OBS_HINGE", "OBS_POS", "OBS_QUAT", "OBS_TIME",
           "run_ticks"]


def _load_mj_step() -> ctypes._CFuncPtr:  # type: ignore[name-defined]
    """MuJoCo's C ``mj_step(const mjModel*, mjData*)`` from the library the bindings use."""
    path = os.path.join(os.path.dirname(mujoco.__file__), f"libmujoco.so.{mujoco.__version__}")
    if not os.path.isfile(path):
        candidates = sorted(f for f in os.listdir(os.path.dirname(mujoco.__file__))
                            if f.startswith("libmujoco.so"))
        if not candidates:
            raise ImportError(f"no libmujoco.so beside {mujoco.__file__}")
        path = os.path.join(os.path.dirname(mujoco.__file__), candidates[-1])
    fn = ctypes.CDLL(path).mj_step
    fn.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
    fn.restype = None
    return fn


_mj_step = _load_mj_step()  # kept alive: the library stays loaded
MJ_STEP_ADDRESS: int = int(ctypes.cast(_mj_step, ctypes.c_void_p).value or 0)
"""The address of MuJoCo's C ``mj_step`` (what ``sim_ticks`` calls)."""

run_ticks = sim_ticks
"""``hiro_driver.kernels.sim_ticks``: the compiled batch (its first argument is
``MJ_STEP_ADDRESS``)."""


