"""The registry of simulator tasks: one module per task, collected here (pure).

Each module ``hiro_sim.tasks.<name>`` defines ``TASK``, a :class:`TaskSpec` named ``<name>``
(its object and the object's MJCF, placement randomisation, start height, rail timing, the
virtual wearer's synergy and manipulation, and its success detector).  The scene builder,
the simulation, the rail profile, the wearer and the nodes ask this registry (``TASKS``,
:func:`task_spec`); none of them knows a task by name.  Adding a task = adding a module.

``spec`` (what a task is) and ``hook`` (the hook grasp three tasks share) are the registry's
helpers, not tasks.  ``hiro_msgs_py.tasks.BC_TASKS`` (the paper's five behaviour-cloning
tasks) must all be here; they come first, in the paper's order, then the others by name.
"""

from __future__ import annotations

import importlib
import pkgutil
from typing import Final

from hiro_msgs_py.tasks import BC_TASKS
from hiro_sim.errors import TaskError
from hiro_sim.tasks.spec import RailTiming, Sweep, Synergy, TaskSpec

_HELPERS: Final[frozenset[str]] = frozenset({"spec", "hook"})


def _discover() -> dict[str, TaskSpec]:
    found: dict[str, TaskSpec] = {}
    for info in pkgutil.iter_modules(__path__):
        if info.name in _HELPERS or info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        spec = getattr(module, "TASK", None)
        if not isinstance(spec, TaskSpec) or spec.name != info.name:
            raise TaskError(f"task module {module.__name__} must define TASK, a TaskSpec named {info.name!r}")
        found[spec.name] = spec
    missing = [t for t in BC_TASKS if t not in found]
    if missing:
        raise TaskError(f"behaviour-cloning tasks {missing} have no module in {__name__}")
    order = [*BC_TASKS, *sorted(set(found) - set(BC_TASKS))]
    return {name: found[name] for name in order}


TASKS: Final[dict[str, TaskSpec]] = _discover()
"""Every simulator task by name (the five BC tasks first, in the paper's order)."""


def task_spec(name: str) -> TaskSpec:
    """The TaskSpec of ``name`` or TaskError listing the known tasks."""
    try:
        return TASKS[name]
    except KeyError:
        raise TaskError(f"unknown task {name!r}; known tasks: {sorted(TASKS)}") from None


__all__ = ["TASKS", "RailTiming", "Sweep", "Synergy", "TaskSpec", "task_spec"]
