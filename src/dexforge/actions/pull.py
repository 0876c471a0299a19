"""pull: an articulated part toward the robot (a drawer: the same as ``open``); a free object: drag it
``PULL_DISTANCE`` m toward the robot along the table (a push in the other direction)."""

from __future__ import annotations

from dexforge.actions._articulate import ArticulateAction
from dexforge.actions._carry import CarryAction
from dexforge.actions.base import StepContext, register

PULL_DISTANCE = 0.12
"""Metres a free object is pulled toward the robot (-x) when no destination is named."""


class _Drag(CarryAction):
    name = "pull"
    carry_lift = 0.0
    default_offset = (-PULL_DISTANCE, 0.0, 0.0)

    def height_term(self, f) -> str:
        return "-torch.abs(h).clamp(max=0.3)"


_OPEN = ArticulateAction()
_DRAG = _Drag()


@register
class Pull(ArticulateAction):
    name = "pull"
    words = ("pull", "drag")
    summary = "pull a part open (drawer) or drag a free object toward the robot"
    uses_dest = True
    obs_goal = True
    default_offset = (-PULL_DISTANCE, 0.0, 0.0)

    def _impl(self, f):
        return _OPEN if f.joint is not None else _DRAG

    def weights(self, f):
        return self._impl(f).weights(f)

    def terms_source(self, f) -> str:
        if f.joint is not None:
            return super().terms_source(f)
        return _DRAG.terms_source(f)

    def success_source(self, f) -> str:
        if f.joint is not None:
            return super().success_source(f)
        return _DRAG.success_source(f)

    def prior(self, sim, rs, f, init_q, cfg):
        if f.joint is not None:
            return super().prior(sim, rs, f, init_q, cfg)
        return _DRAG.prior(sim, rs, f, init_q, cfg)

    def generic_prior(self, sim, rs, f, init_q, cfg):
        if f.joint is not None:
            return super().generic_prior(sim, rs, f, init_q, cfg)
        return _DRAG.generic_prior(sim, rs, f, init_q, cfg)

    def control_mode(self, ctx: StepContext) -> str:
        slide = any(j["type"] == "slide" for j in ctx.joints)
        return "arm_two_finger" if slide else "both"

    def decompose(self, ctx: StepContext) -> dict:
        if ctx.joints:
            return {"method": "RL", "control_joint": self.control_mode(ctx),
                    "success": f"{ctx.handle_joint or 'the joint'} of the {ctx.word} is at least 60% open"}
        return {"method": "RL", "control_joint": "arm",
                "success": f"the {ctx.word} is within 0.04 m of a point 0.12 m closer to the robot"}
