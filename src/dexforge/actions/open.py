"""open: swing / slide an articulated part (door, drawer, lid) to at least ``open_fraction`` of its range."""

from __future__ import annotations

from dexforge.actions._articulate import ArticulateAction
from dexforge.actions.base import StepContext, register


@register
class Open(ArticulateAction):
    name = "open"
    words = ("open",)
    summary = "swing or slide an articulated part open (door, drawer, lid)"

    def control_mode(self, ctx: StepContext) -> str:
        slide = any(j["type"] == "slide" for j in ctx.joints)
        return "arm_two_finger" if slide else "both"

    def decompose(self, ctx: StepContext) -> dict:
        return {"method": "RL", "control_joint": self.control_mode(ctx),
                "success": f"{ctx.handle_joint or 'the joint'} of the {ctx.word} is at least 60% open"}
