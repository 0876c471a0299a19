"""move: carry the held object to a point above the destination ("hold the apple above the bowl").

Motion-planning by default: lift straight up, then a collision-checked plan that ignores the held object
(:class:`~dexforge.actions._carry.CarryAction`). Success: within the horizontal tolerance, held (>= 2 finger
groups, fingertips near), its bottom above the destination's top, at the target height when known.
"""

from __future__ import annotations

from dexforge.actions._carry import CarryAction
from dexforge.actions.base import ActionConfig, StepContext, register
from dexforge.actions.codegen import dest_top

RIM_CLEARANCE = 0.02
"""Metres a carried object's origin (its bottom) must be above the destination's top to be "above" it."""
CARRY_HEIGHT_TOL = 0.05
"""Metres a carried object may be off the stage target's height (success, when the target is known)."""
ABOVE_DEST = 0.12
"""Metres above the destination's top of the decomposer's carry target."""
ABOVE_FLAT = 0.07
"""Metres above a flat support's top (no container, at most ``FLAT_HEIGHT`` tall: a book, a plate) of the carry
target: released from 12 cm above the book, the opening hand flung the block off it (stack release 0/8 on
``franka_leap``; 1/8 at 4 cm and at 7 cm)."""
FLAT_HEIGHT = 0.06


def flat_support(info: dict | None) -> bool:
    """A destination's library entry (``container``, ``size_m``) is a flat support: no container, at most
    :data:`FLAT_HEIGHT` tall (the book). The carry ends :data:`ABOVE_FLAT` above it and ``release`` sets the
    object down on it."""
    return bool(info) and not info.get("container") and float((info.get("size_m") or [0, 0, 1])[2]) <= FLAT_HEIGHT


ABOVE_PART = 0.07
"""Metres above a drawer's top of the carry target over its open part (``targets`` ``inside``): the carried
object clears the chest and drops less than from ``ABOVE_DEST``."""
OPEN_FRACTION = 0.6
"""Opening (fraction of the slide's range) a drawer is assumed to have when the carry target is resolved
before the pull stage ran (the feasibility check at the home state): the pull's default success fraction."""


@register
class Move(CarryAction):
    name = "move"
    words = ("move", "carry", "transport", "bring")
    summary = "carry the held object to a point above the destination"

    def default_config(self) -> ActionConfig:
        return ActionConfig(weights=super().default_config().weights, method="motion_planning",
                            control_mode="arm", schedule_steps=150)

    def extra_success(self, f) -> str:
        o = repr(f.object)
        base = f"env.object_pos({f.dest!r})[:, 2]" if f.dest is not None else f"env.start_object_pos({o})[:, 2]"
        top = dest_top(f) if f.dest is not None else 0.0
        out = (f"    rise = obj[:, 2] - {base}\n"
               f"    ok = ok & (rise > {top + RIM_CLEARANCE:.4f}) & (n_touch >= 2) & (tip_d < 0.1)\n")
        if f.dest is not None and f.target_height is not None:
            out += (f"    ok = ok & (torch.abs(rise - {f.target_height:.4f}) < "
                    f"{max(CARRY_HEIGHT_TOL, f.distance):.4f})\n")
        return out

    def decompose(self, ctx: StepContext) -> dict:
        dest = ctx.target or ctx.object
        info = ctx.target_info or {}
        flat = flat_support(info)
        target = {"object": dest, "anchor": "top", "offset": [0.0, 0.0, ABOVE_FLAT if flat else ABOVE_DEST],
                  "approach": "top"}
        slide = next((j for j in info.get("articulated_joints") or [] if j.get("type") == "slide"), None)
        if slide is not None and info.get("container"):  # a drawer: over its open part, not the chest's top
            lo, hi = (float(v) for v in slide.get("range", (0.0, 0.0)))
            target = {"object": dest, "inside": slide["name"], "open_q": round(lo + OPEN_FRACTION * (hi - lo), 4),
                      "anchor": "top", "offset": [0.0, 0.0, ABOVE_PART], "approach": "top"}
        return {"method": "motion_planning", "control_joint": "arm", "target": target,
                "success": f"the {ctx.word} is held within 0.04 m (horizontally) above the {dest.replace('_', ' ')}"}
