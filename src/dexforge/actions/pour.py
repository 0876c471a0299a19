"""pour: tilt the held object (pour, tilt, turn upside down), above a destination when one is named.

The prior turns the palm about a horizontal axis through the arm while squeezing. Angle: the sentence's
degrees, else 90 degrees (``UPSIDE_DOWN`` for "upside down").
"""

from __future__ import annotations

import math

from dexforge.actions._turn import OVERTURN, TurnAction
from dexforge.actions.base import StepContext, register
from dexforge.actions.goals import FREE_SQUEEZE
from dexforge.control import primitives as P

UPSIDE_DOWN = math.radians(160.0)
"""Angle (rad) that counts as upside down (a full 180 degrees is rarely reached in a grip)."""


@register
class Pour(TurnAction):
    name = "pour"
    words = ("pour", "tilt", "upside down", "invert", "flip")
    patterns = (r"\b(?:turn|flip|rotate)\b[\w\s]*?\bupside down\b",)
    summary = "tilt the held object (pour, tilt, turn upside down)"
    uses_dest = True
    tilt = True

    def prior(self, sim, rs, f, init_q, cfg):
        if f.joint is None:  # a free object: hold the grasp's targets with a slight squeeze (as lift and carry
            # do); re-running the closing synergy from the start targets let the bottle drop within 20 steps
            return P.Rotate(sim, f.angle + OVERTURN, cfg, tilt=True, squeeze=FREE_SQUEEZE)
        return super().prior(sim, rs, f, init_q, cfg)

    def parse(self, f, success, numbers) -> None:
        super().parse(f, success, numbers)
        if numbers["degrees"] is None and "upside down" in success:
            f.angle = UPSIDE_DOWN

    def decompose(self, ctx: StepContext) -> dict:
        flip = "upside down" in ctx.text.lower()
        if flip:
            return {"method": "RL", "control_joint": "both",
                    "success": f"the {ctx.word} is turned at least 160 degrees (upside down) while held"}
        above = f" above the {ctx.target.replace('_', ' ')}" if ctx.target else ""
        return {"method": "RL", "control_joint": "both",
                "success": f"the {ctx.word} is tilted more than 90 degrees{above}"}
