"""press: push a button / trigger (a functional object's activation joint) past its activation threshold.

The prior moves the palm so the index fingertip reaches the activation site, then 1 cm past it: it moves the
arm, so the control mode is ``both`` (the ``three_finger`` mode it used to get froze the arm).
"""

from __future__ import annotations

from dexforge.actions.base import Action, ActionConfig, StepContext, register
from dexforge.control import primitives as P

PRESS_DEPTH = 0.025
"""Metres past the activation site, along the button's actuation direction, the tuned prior drives the index
fingertip (the finger yields under the button's spring: on ``franka_leap`` 1 cm left the air duster's button at
1.3 of the 2.5 mm it needs, 0/8; 2.5 cm on the straight line from the fingertip's start slid off the button)."""


def actuation_dir(obj: str):
    """``sim -> [N, 3]``: the unit direction the object's button or trigger moves when pressed (the z axis of
    its ``actuation_dir`` site)."""
    import numpy as np

    def fn(sim):
        sid = sim.layout.objects[obj].site_ids["actuation_dir"]
        return np.stack([sim.world_data(w).site_xmat[sid].reshape(3, 3)[:, 2] for w in range(sim.num_envs)])

    return fn


@register
class Press(Action):
    name = "press"
    words = ("press", "push the button", "click", "trigger", "activate", "switch on", "actuate")
    summary = "press a button or trigger past its activation threshold"
    anchor_site = "activation"

    def default_config(self) -> ActionConfig:
        return ActionConfig(weights={"reach": 1.0, "reach_fine": 0.5, "pressed": 3.0, "action": 0.01},
                            control_mode="both", schedule_steps=70)

    def terms_source(self, f) -> str:
        return (
            "    near = tips.min(-1).values\n"
            f"    pressed = env.activated({f.object!r}).double()\n"
            "    return {'reach': 1 - torch.tanh(10 * near), 'reach_fine': 1 - torch.tanh(50 * near),\n"
            "            'pressed': pressed, 'action': act}\n"
        )

    def success_source(self, f) -> str:
        return f"    ok = env.activated({f.object!r})\n"

    def prior(self, sim, rs, f, init_q, cfg):
        from dexforge.actions.goals import object_point

        return P.Press(sim, object_point(f), cfg, depth=PRESS_DEPTH, dir_fn=actuation_dir(f.object))

    def decompose(self, ctx: StepContext) -> dict:
        return {"method": "RL", "control_joint": "both",
                "success": f"the {ctx.info.get('activation_joint', 'button')} of the {ctx.word} passes its "
                           "activation threshold"}
