"""Control modes (which robot joints a stage may move) and the action -> joint-target mapping.

Actions are normalised to [-1, 1] per free joint:

* ``delta`` (default): ``target += action * delta_scale`` (rad or m per control step);
* ``absolute``: the action maps linearly onto the joint's limits (``-1`` = lower, ``+1`` = upper).

Targets are clipped to the joint limits. Frozen joints keep the target (and value) they had when the mode
was set; the action holds only the free joints, in robot joint order.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from dexforge.errors import ConfigError
from dexforge.scene.config import CONTROL_MODES
from dexforge.sim.layout import SimLayout

ActionType = Literal["delta", "absolute", "ee_delta"]

MODE_GROUPS: dict[str, tuple[str, ...]] = {
    "arm": ("arm",),
    "hand": ("hand",),
    "both": ("arm", "hand"),
    "three_finger": ("thumb", "index", "middle"),
    "arm_two_finger": ("arm", "thumb", "middle"),
    "lift_inspire": ("wrist_lift", "hand"),
}
"""Control mode -> joint groups whose joints are free (every other robot joint is frozen)."""


@dataclass(frozen=True)
class ControlSpec:
    """How actions drive the robot."""

    mode: str = "both"
    """Control mode: one of ``arm``, ``hand``, ``both``, ``three_finger``, ``arm_two_finger``, ``lift_inspire``."""
    action_type: ActionType = "delta"
    """``delta`` (target increments), ``absolute`` (targets over the joint range) or ``ee_delta`` (palm delta
    pose by IK on the arm, then deltas for the free hand joints)."""
    delta_scale: float = 0.05
    """Target increment per control step at action 1 (rad or m)."""


def free_joints(layout: SimLayout, mode: str) -> np.ndarray:
    """Indices (into the J robot joints, sorted) of the joints ``mode`` leaves free."""
    if mode not in MODE_GROUPS:
        raise ConfigError(f"unknown control mode '{mode}' (modes: {', '.join(CONTROL_MODES)})", "control_joint")
    if mode == "both":
        return np.arange(layout.num_joints, dtype=np.int64)
    idx: list[np.ndarray] = []
    for g in MODE_GROUPS[mode]:
        ix = layout.groups.get(g)
        if ix is None or len(ix) == 0:
            have = ", ".join(k for k, v in layout.groups.items() if len(v)) or "none"
            raise ConfigError(
                f"control mode '{mode}' needs the robot joint group '{g}', which this robot lacks "
                f"(its groups: {have}); choose another mode",
                "control_joint",
            )
        idx.append(np.asarray(ix, dtype=np.int64))
    return np.unique(np.concatenate(idx))


def action_to_targets(
    action: np.ndarray,  # [N, A]
    targets: np.ndarray,  # [N, J] current targets
    free: np.ndarray,  # [A]
    joint_range: np.ndarray,  # [J, 2]
    spec: ControlSpec,
) -> np.ndarray:
    """New joint targets [N, J] (a copy) from normalised actions on the free joints."""
    a = np.clip(action, -1.0, 1.0)
    new = targets.copy()
    lo, hi = joint_range[free, 0], joint_range[free, 1]
    if spec.action_type == "absolute":
        finite = np.isfinite(lo) & np.isfinite(hi)
        mid = np.where(finite, 0.5 * (lo + hi), 0.0)
        half = np.where(finite, 0.5 * (hi - lo), 1.0)
        new[:, free] = mid + a * half
    else:
        new[:, free] = targets[:, free] + a * spec.delta_scale
    new[:, free] = np.clip(new[:, free], lo, hi)
    return new
