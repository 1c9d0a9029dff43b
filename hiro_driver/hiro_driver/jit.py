"""How the project compiles its kernels (numba), and where the compiled code is cached.

``njit`` is ``numba.njit`` with the project's settings:

* ``cache=True``: the machine code is written to disk on the first call and loaded by later
  processes (a cold compile of ``kernels.hand_tick`` takes seconds; a cached load milliseconds).
  numba picks the directory: ``$NUMBA_CACHE_DIR`` when set, else ``__pycache__`` beside the
  source file when writable (with ``colcon build --symlink-install`` that is the package's
  source tree, ignored by git), else ``$XDG_CACHE_HOME/numba`` (``~/.cache/numba``).  Files are
  written to a temporary name and renamed into place, so processes that compile the same
  kernel at the same time are safe (each compiles; the last rename wins; readers see whole
  files).  A changed source file invalidates its entries.
* ``error_model="numpy"``: a division by zero gives inf/NaN as in numpy (not an exception).
* no ``fastmath``: IEEE arithmetic, so a kernel gives the numbers of the numpy code it replaces.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

import numba

F = TypeVar("F", bound=Callable[..., Any])

JIT_OPTIONS: dict[str, Any] = {"cache": True, "error_model": "numpy", "fastmath": False}
"""The options every project kernel is compiled with."""


def njit(func: F) -> F:
    """Compile ``func`` lazily (on its first call, or from the cache) with ``JIT_OPTIONS``."""
    return numba.njit(**JIT_OPTIONS)(func)  # type: ignore[no-any-return]


def njit_nogil(func: F) -> F:
    """``njit`` that also releases the GIL while the compiled code runs (``nogil=True``), for
    long kernels that other Python threads should run beside (the simulator's batches)."""
    return numba.njit(nogil=True, **JIT_OPTIONS)(func)  # type: ignore[no-any-return]
