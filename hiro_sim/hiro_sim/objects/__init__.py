"""Task objects (pure): ``ObjectSpec`` (material, placement) and one geometry per kind of
object, each with its sizes, its resting pose and its MJCF.  A task module picks one."""

from hiro_sim.objects.base import (
    FreeObject,
    ObjectGeometry,
    ObjectPose,
    ObjectSpec,
    free_body,
    geom_common,
    sample_pose,
)
from hiro_sim.objects.cage import CAGE_SEGMENTS, Cage
from hiro_sim.objects.egg_crate import EggCrate, egg_crate_bump_vertices
from hiro_sim.objects.faucet import FAUCET_HANDLE_HEIGHT, Faucet
from hiro_sim.objects.mug import Mug
from hiro_sim.objects.primitives import Box, Cylinder, Sphere

__all__ = [
    "CAGE_SEGMENTS",
    "FAUCET_HANDLE_HEIGHT",
    "Box",
    "Cage",
    "Cylinder",
    "EggCrate",
    "Faucet",
    "FreeObject",
    "Mug",
    "ObjectGeometry",
    "ObjectPose",
    "ObjectSpec",
    "Sphere",
    "egg_crate_bump_vertices",
    "free_body",
    "geom_common",
    "sample_pose",
]
