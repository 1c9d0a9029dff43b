"""The compiled kernels (hiro_driver.kernels): the on-disk cache and the driver-side paths.

The numbers themselves are checked against the plain-numpy references in
hiro_sim/test/test_fast_paths.py (PID, controller, potentiometers, motors, whole trajectories).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hiro_driver.calibration import Calibration, default_calibration_path
from hiro_driver.jit import JIT_OPTIONS

# Runs the driver's per-sample path once (calibration, potentiometers, controller + PID) and
# reports what the cache did and the numbers it got.
PROBE = r"""
import json, numpy as np
from hiro_driver import kernels
from hiro_driver.calibration import Calibration, default_calibration_path
from hiro_driver.controller import ControllerConfig, HandController, Mode
from hiro_driver.limits import default_limits
from hiro_driver.sensor_model import PotentiometerModel
cal = Calibration.load(default_calibration_path())
pots = PotentiometerModel(cal, seed=3)
lim = default_limits()
q = cal.to_radians(pots.read(0.5 * (lim.lower + lim.upper)))
ctrl = HandController(ControllerConfig(), default_limits())
ctrl.set_mode(Mode.POSITION, 0.0, q)
ctrl.set_joint_targets(0.3 * lim.lower + 0.7 * lim.upper, 0.0)
ctrl.update(0.0, q)
duties = ctrl.update(0.002, q)
names = ["pot_counts", "counts_to_radians", "controller_output"]
print(json.dumps({"duties": duties.tolist(), "q": q.tolist(),
                  "hits": {n: sum(getattr(kernels, n).stats.cache_hits.values()) for n in names},
                  "misses": {n: sum(getattr(kernels, n).stats.cache_misses.values()) for n in names}}))
"""


def _probe_env(cache: Path) -> dict[str, str]:
    return {**os.environ, "NUMBA_CACHE_DIR": str(cache)}


def test_kernels_are_compiled_with_the_project_options() -> None:
    from hiro_driver import kernels

    assert JIT_OPTIONS["cache"] is True and JIT_OPTIONS["fastmath"] is False
    for name in ("pot_counts", "counts_to_radians", "pid_kernel", "controller_output", "motor_commands", "hand_tick"):
        fn = getattr(kernels, name)
        assert fn.targetoptions.get("fastmath") in (None, False), name
        assert fn._cache.__class__.__name__ == "FunctionCache", name  # cache=True


@pytest.mark.slow
def test_cache_is_created_reused_and_safe_for_concurrent_first_compiles(tmp_path: Path) -> None:
    """Two processes compile into an empty cache directory at the same time: both succeed with
    the same numbers and leave whole cache files; a third process only loads them."""
    cache = tmp_path / "numba-cache"  # does not exist yet: numba creates it
    env = _probe_env(cache)
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", PROBE], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        for _ in range(2)
    ]
    outs = []
    for p in procs:
        out, err = p.communicate(timeout=300)
        assert p.returncode == 0, err
        outs.append(json.loads(out.strip().splitlines()[-1]))
    assert outs[0]["duties"] == outs[1]["duties"] and outs[0]["q"] == outs[1]["q"]
    index = list(cache.rglob("kernels.*.nbi"))
    data = list(cache.rglob("kernels.*.nbc"))
    assert index and data, sorted(p.name for p in cache.rglob("*"))
    assert not list(cache.rglob("*.tmp.*")), "a half-written cache file was left behind"
    third = subprocess.run(
        [sys.executable, "-c", PROBE], env=env, capture_output=True, text=True, timeout=300, check=True
    )
    result = json.loads(third.stdout.strip().splitlines()[-1])
    assert result["duties"] == outs[0]["duties"]
    assert all(n >= 1 for n in result["hits"].values()), result
    assert all(n == 0 for n in result["misses"].values()), result


def test_to_radians_keeps_any_leading_shape_and_rejects_a_wrong_one() -> None:
    cal = Calibration.load(default_calibration_path())
    adc = np.arange(2 * 3 * 15, dtype=np.uint16).reshape(2, 3, 15) + 1000
    got = cal.to_radians(adc)
    assert got.shape == (2, 3, 15)
    assert np.array_equal(got, cal.sign * (adc - cal.offset) * cal.scale)
    with pytest.raises(ValueError, match="shape"):
        cal.to_radians(np.zeros(14))


# Two modules in a temporary package: ``callee`` holds a kernel, ``caller`` one that calls it,
# compiled with the project's njit, once with ``calls=(callee,)`` and once without.
CALLEE = """
from hiro_driver.jit import njit
SCALE = {scale}
@njit
def scaled(x):
    return SCALE * x
"""
CALLER = """
from hiro_driver.jit import njit
import callee
from callee import scaled
@njit(calls=(callee,))
def keyed(x):
    return scaled(x) + 1.0
@njit
def unkeyed(x):
    return scaled(x) + 1.0
"""
CALL = (
    "import json, caller; print(json.dumps({'keyed': caller.keyed(2.0), "
    "'unkeyed': caller.unkeyed(2.0), 'hits': sum(caller.keyed.stats.cache_hits.values())}))"
)


@pytest.mark.slow
def test_a_kernel_keyed_on_the_module_it_calls_is_recompiled_when_that_module_changes(tmp_path: Path) -> None:
    """``njit(calls=...)``: an edit of the called module alone recompiles the caller on its next
    first call; numba's own stamp (the caller's file) keeps the stale machine code."""
    src, cache = tmp_path / "src", tmp_path / "cache"
    src.mkdir()
    (src / "caller.py").write_text(CALLER)
    env = {**_probe_env(cache), "PYTHONPATH": f"{src}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}

    def run(scale: float) -> dict[str, float]:
        (src / "callee.py").write_text(CALLEE.format(scale=scale))
        out = subprocess.run(
            [sys.executable, "-c", CALL], env=env, capture_output=True, text=True, timeout=300, check=True
        )
        return json.loads(out.stdout.strip().splitlines()[-1])  # type: ignore[no-any-return]

    first = run(3.0)
    assert first == {"keyed": 7.0, "unkeyed": 7.0, "hits": 0}
    assert run(3.0)["hits"] == 1  # unchanged sources: loaded from the cache
    changed = run(5.0)  # only the callee's file changed
    assert changed["keyed"] == 11.0 and changed["hits"] == 0  # recompiled
    assert changed["unkeyed"] == 7.0  # numba's stamp alone: the stale code (why calls= exists)
