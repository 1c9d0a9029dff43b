"""How the project compiles its kernels (numba), and where the compiled code is cached.

``njit`` is ``numba.njit`` with the project's settings:

* ``cache=True``: the machine code is written to disk on the first call and loaded by later
  processes (a cold compile of ``kernels.hand_tick`` takes seconds; a cached load milliseconds).
  numba picks the directory: ``$NUMBA_CACHE_DIR`` when set, else ``__pycache__`` beside the
  source file when writable (with ``colcon build --symlink-install`` that is the package's
  source tree, ignored by git), else ``$XDG_CACHE_HOME/numba`` (``~/.cache/numba``).  Files are
  written to a temporary name and renamed into place, so processes that compile the same
  kernel at the same time are safe (each compiles; the last rename wins; readers see whole
  files).
* ``error_model="numpy"``: a division by zero gives inf/NaN as in numpy (not an exception).
* no ``fastmath``: IEEE arithmetic, so a kernel gives the numbers of the numpy code it replaces.

**When a cached entry is stale.**  numba stamps a kernel's cache index with a hash of the
kernel's own source file only.  A kernel that calls a compiled function of *another* file has
that function's machine code linked into its own cached code, so an edit of the other file
alone would leave the old code in use.  A kernel that calls into other modules names them:
``njit(calls=(module, ...))`` gives it a ``KernelCache``, whose stamp is the hashes of the
kernel's file, of every file named and of this file (the compile options).  A change to any of
them makes the index stale, and the kernel is compiled afresh on its next first call.  Kernels
that call only functions of their own file keep numba's own cache (their file's hash).
"""

from __future__ import annotations

import hashlib
import inspect
from collections.abc import Callable, Sequence
from pathlib import Path
from types import ModuleType
from typing import Any, TypeVar, overload

import numba
from numba.core.caching import FunctionCache, IndexDataCacheFile

F = TypeVar("F", bound=Callable[..., Any])

JIT_OPTIONS: dict[str, Any] = {"cache": True, "error_model": "numpy", "fastmath": False}
"""The options every project kernel is compiled with."""


def _file_hash(path: str) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


class KernelCache(FunctionCache):
    """numba's on-disk function cache, stamped with the hashes of several source files: the
    kernel's own, those of the modules it calls (``calls``) and ``jit.py``'s.  The entries live
    where numba puts them (see the module docstring); only the freshness stamp differs."""

    def __init__(self, py_func: Callable[..., Any], calls: Sequence[ModuleType]) -> None:
        super().__init__(py_func)
        files = [inspect.getfile(py_func), __file__, *(inspect.getfile(m) for m in calls)]
        self.source_files: tuple[str, ...] = tuple(files)
        """The files whose contents the cached entries depend on."""
        stamp = tuple(_file_hash(f) for f in files)
        self._cache_file = IndexDataCacheFile(
            cache_path=self._cache_path, filename_base=self._impl.filename_base, source_stamp=stamp
        )


def _compile(func: F, calls: Sequence[ModuleType], nogil: bool) -> F:
    dispatcher = numba.njit(nogil=nogil, **JIT_OPTIONS)(func)
    if calls:
        dispatcher._cache = KernelCache(dispatcher.py_func, calls)
    return dispatcher  # type: ignore[no-any-return]


@overload
def njit(func: F) -> F: ...
@overload
def njit(*, calls: Sequence[ModuleType]) -> Callable[[F], F]: ...
def njit(func: F | None = None, *, calls: Sequence[ModuleType] = ()) -> F | Callable[[F], F]:
    """Compile ``func`` lazily (on its first call, or from the cache) with ``JIT_OPTIONS``.

    ``calls``: the other modules whose compiled functions ``func`` calls (``KernelCache``)."""
    if func is None:
        return lambda f: _compile(f, calls, nogil=False)
    return _compile(func, calls, nogil=False)


def njit_nogil(*, calls: Sequence[ModuleType] = ()) -> Callable[[F], F]:
    """``njit`` that also releases the GIL while the compiled code runs (``nogil=True``), for
    long kernels that other Python threads should run beside (the simulator's batches)."""
    return lambda f: _compile(f, calls, nogil=True)
