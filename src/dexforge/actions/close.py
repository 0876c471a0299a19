"""close: push an articulated part shut (within ``open_fraction`` of closed; default 5 %)."""

from __future__ import annotations

from dexforge.actions._articulate import ArticulateAction
from dexforge.actions.base import StepContext, register

CLOSED_FRACTION = 0.05
"""Fraction of the range under which the part counts as closed when the sentence gives no percentage."""


@register
class Close(ArticulateAction):
    name = "close"
    words = ("close", "shut")
    summary = "push an articulated part shut"
    closing = True

    def parse(self, f, success, numbers) -> None:
        super().parse(f, success, numbers)
        if numbers["percent"] is None:
            f.open_fraction = CLOSED_FRACTION

    def control_mode(self, ctx: StepContext) -> str:
        return "arm"

    def decompose(self, ctx: StepContext) -> dict:
        return {"method": "RL", "control_joint": "arm",
                "success": f"{ctx.handle_joint or 'the joint'} of the {ctx.word} is within 5% of closed"}
