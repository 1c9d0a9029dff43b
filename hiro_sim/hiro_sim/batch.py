"""MuJoCo's C ``mj_step`` for the compiled batch (``hiro_sim.kernels.sim_ticks``): its address.

The batch calls it by address (an integer argument, through the ``kernels.call_step``
intrinsic), not as a ctypes object, so numba can cache the compiled loop on disk like the other
kernels (a ctypes global would make it uncacheable, ~2-3 s of compiling per process).  Kept
apart from ``kernels`` so that the log layouts there import without MuJoCo.
"""

from __future__ import annotations

import ctypes
import os

import mujoco

__all__ = ["MJ_STEP_ADDRESS"]


def _load_mj_step() -> ctypes._CFuncPtr:  # type: ignore[name-defined]
    """MuJoCo's C ``mj_step(const mjModel*, mjData*)`` from the library the bindings use."""
    path = os.path.join(os.path.dirname(mujoco.__file__), f"libmujoco.so.{mujoco.__version__}")
    if not os.path.isfile(path):
        candidates = sorted(f for f in os.listdir(os.path.dirname(mujoco.__file__)) if f.startswith("libmujoco.so"))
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
