"""The grasp-and-lift tasks of Fig. 9 share their shape (a helper of the registry, not a task)."""

from __future__ import annotations

from hiro_msgs_py.tasks import APPROACH_HEIGHT_M
from hiro_sim.objects import ObjectSpec
from hiro_sim.success import LiftDetector
from hiro_sim.tasks.spec import OPEN_PRESHAPE, RailTiming, Synergy, TaskSpec, hand_shape


def lift_task(
    name: str, description: str, obj: ObjectSpec, timing: RailTiming, **grasp: tuple[float, float, float]
) -> TaskSpec:
    """Approach from ``APPROACH_HEIGHT_M`` above in the open pre-shape, close toward ``grasp``
    (per finger ``(roll, pitch, pip)`` deg; fingers not named stay open), lift; success = the
    lift detector."""
    return TaskSpec(
        name=name,
        description=description,
        obj=obj,
        start_height=APPROACH_HEIGHT_M,
        detector=LiftDetector,
        timing=timing,
        synergy=Synergy(hand_shape(**OPEN_PRESHAPE), hand_shape(**grasp)),
    )


__all__ = ["lift_task"]
