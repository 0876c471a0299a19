"""One planned motion of a motion-planning stage (:class:`PlanSegment`), shared by the action modules that
define a stage's plan (:mod:`dexforge.actions`) and the executor that runs it (:mod:`dexforge.learn.eval`)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np


@dataclass
class PlanSegment:
    """One planned motion of a motion-planning stage."""

    goal: Callable[[object, int], tuple[np.ndarray, np.ndarray]]
    """``goal(sim, world) -> (pos [3], quat [4])``: the palm pose, evaluated when the segment starts."""
    ignore_objects: list[str] = field(default_factory=list)
    """Objects the collision check ignores (final approach, held object)."""
    name: str = ""
    squeeze_point: Callable[[object], np.ndarray] | None = None
    """``sim -> [N, 3]``: a held object's point; while the segment runs the hand keeps closing around it
    (grasp synergy, :func:`~dexforge.control.primitives.closing_posture`) instead of holding its targets."""
    pre_steps: int = 0
    """Control steps the arm holds at the start (the grip builds up before a held object is lifted)."""
    cartesian: bool = False
    """Execute as a straight palm line (position + slerped orientation) tracked by
    :class:`~dexforge.control.primitives.PalmController` instead of a planned joint-space path: the final
    approach, where a joint-space straight line sweeps the hand through the object."""
    cartesian_steps: int = 60
    """Control steps of a Cartesian segment (the line takes 60 % of them, the rest settles)."""
    max_joint_speed: float | None = None
    """Peak arm joint speed (rad/s) of the planned trajectory; None: the planner default (1 rad/s). Carrying a
    free object uses a lower speed: at 1 rad/s the palm moved at ~0.4 m/s and flung the apple out of a
    3-finger grip (docs/policy.md)."""
    squeeze: float = 0.0
    """Radians every closed-ish hand joint moves further (from its range centre) while the segment runs, ramped
    in over the ``pre_steps``: a held free object's grip. A stage restored from the grasp's end states starts
    with the hand targets at the measured angles (no grip force at all), so holding them drops the object."""
