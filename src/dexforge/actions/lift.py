"""lift: raise the held object ``lift_height`` m above its start.

The prior raises the palm (a little more than the success height: the object lags) while the hand holds
its grip; on free objects the tuned prior squeezes slightly (``FREE_SQUEEZE``), on a handle it keeps
closing around the handle point.
"""

from __future__ import annotations

from dexforge.actions.base import Action, ActionConfig, StepContext, register
from dexforge.actions.goals import FREE_SQUEEZE, object_point
from dexforge.control import primitives as P

LIFT_MARGIN = 0.04
"""Metres the tuned prior lifts beyond the success height (the grip lets the object sag)."""
DROPPED = 0.05
"""Metres below its start at which a lifted object counts as dropped (fail)."""
HAND_AWAY = 0.3
"""Metres between palm and object at which the object counts as lost (fail)."""


@register
class Lift(Action):
    name = "lift"
    words = ("lift", "raise", "pick up")
    summary = "raise the held object above its start"
    obs_rise = True

    def default_config(self) -> ActionConfig:
        return ActionConfig(weights={"tips": 0.5, "touch": 0.5, "lift": 2.0, "action": 0.01}, schedule_steps=70)

    def parse(self, f, success, numbers) -> None:
        metres = numbers["metres"]
        super().parse(f, success, {**numbers, "metres": []})
        if metres:
            f.lift_height = metres[0]

    def terms_source(self, f) -> str:
        o, h = repr(f.object), f.lift_height
        return (
            f"    h = env.object_pos({o})[:, 2] - env.start_object_pos({o})[:, 2]\n"
            f"    return {{'tips': 1 - torch.tanh(10 * tip_d), 'touch': n_touch / 5.0,\n"
            f"            'lift': h.clamp(-0.1, {h}) / {h}, 'action': act}}\n"
        )

    def success_source(self, f) -> str:
        o = repr(f.object)
        return (
            f"    h = env.object_pos({o})[:, 2] - env.start_object_pos({o})[:, 2]\n"
            f"    ok = (h >= {f.lift_height}) & (n_touch >= 2)\n"
            f"    bad = bad | (h < -{DROPPED}) | (palm_d > {HAND_AWAY})\n"
        )

    def prior(self, sim, rs, f, init_q, cfg):
        if f.joint is None:  # free object: hold the grasp's targets, a slight squeeze (closing on tips it)
            return P.Lift(sim, f.lift_height + LIFT_MARGIN, cfg, squeeze=FREE_SQUEEZE)
        return P.Lift(sim, f.lift_height + LIFT_MARGIN, cfg, point_fn=object_point(f))

    def generic_prior(self, sim, rs, f, init_q, cfg):
        return P.Lift(sim, f.lift_height, cfg)

    def control_mode(self, ctx: StepContext) -> str:
        return "lift_inspire" if "wrist_lift" in ctx.groups else "both"

    def decompose(self, ctx: StepContext) -> dict:
        return {"method": "RL", "control_joint": self.control_mode(ctx),
                "success": f"the {ctx.word} is 0.10 m above its start while held"}
