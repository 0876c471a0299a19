"""Batched simulation: N worlds of one scene in C threads, control modes, the state/contact API,
domain randomization and Gymnasium environments. See ``docs/env_api.md``."""

from dexforge.sim.batch import BatchSim, default_threads
from dexforge.sim.control import MODE_GROUPS, ControlSpec, free_joints
from dexforge.sim.layout import JointLayout, ObjectLayout, SimLayout, adroit_door_layout, layout_from_built

__all__ = [
    "MODE_GROUPS",
    "BatchSim",
    "ControlSpec",
    "JointLayout",
    "ObjectLayout",
    "SimLayout",
    "adroit_door_layout",
    "default_threads",
    "free_joints",
    "layout_from_built",
]
