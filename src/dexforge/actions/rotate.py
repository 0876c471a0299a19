"""rotate: turn the held object in the hand by ``angle`` (default 90 degrees) about the palm normal.

The prior turns the palm about its normal through the arm while the fingers keep squeezing (there is no
finger-gaiting primitive), so the stage's control mode is ``both``: the ``hand`` mode the decomposer used
to give it froze the arm and left the prior nothing to move.
"""

from __future__ import annotations

from dexforge.actions._turn import TurnAction
from dexforge.actions.base import StepContext, register


@register
class Rotate(TurnAction):
    name = "rotate"
    words = ("rotate", "turn", "twist", "spin")
    summary = "turn the held object in the hand about the palm normal"

    def decompose(self, ctx: StepContext) -> dict:
        return {"method": "RL", "control_joint": "both",
                "success": f"the {ctx.word} turned at least 90 degrees about the vertical while held"}
