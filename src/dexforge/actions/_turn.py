"""Shared by rotate and pour: the held object turns by ``angle`` rad from its start orientation.

Reward: fingertips near and touching, and the turned angle (clamped at the goal). The prior turns the palm
(through the arm) while the hand keeps squeezing, so the control mode frees the arm and the hand.
"""

from __future__ import annotations

from dexforge.actions.base import Action, ActionConfig
from dexforge.actions.goals import object_point
from dexforge.control import primitives as P

OVERTURN = 0.2
"""Radians the tuned prior turns past the success angle (the object lags the palm in the grip)."""


class TurnAction(Action):
    """Base of rotate / pour (``tilt``: the palm turns about a horizontal axis)."""

    obs_rise = True
    tilt = False

    def default_config(self) -> ActionConfig:
        return ActionConfig(weights={"tips": 0.5, "touch": 0.5, "turn": 2.0, "action": 0.01}, control_mode="both",
                            schedule_steps=80)

    def terms_source(self, f) -> str:
        o = repr(f.object)
        return (
            f"    dq = (env.object_quat({o}) * env.start_object_quat({o})).sum(-1).abs().clamp(1e-8, 1 - 1e-8)\n"
            "    ang = 2 * torch.arccos(dq)\n"
            "    return {'tips': 1 - torch.tanh(10 * tip_d), 'touch': n_touch / 5.0,\n"
            f"            'turn': ang.clamp(max={f.angle}) / {f.angle}, 'action': act}}\n"
        )

    def success_source(self, f) -> str:
        o = repr(f.object)
        return (
            f"    dq = (env.object_quat({o}) * env.start_object_quat({o})).sum(-1).abs().clamp(1e-8, 1 - 1e-8)\n"
            f"    ok = (2 * torch.arccos(dq) >= {f.angle}) & (n_touch >= 2)\n"
        )

    def prior(self, sim, rs, f, init_q, cfg):
        return P.Rotate(sim, f.angle + OVERTURN, cfg, point_fn=object_point(f), tilt=self.tilt)

    def generic_prior(self, sim, rs, f, init_q, cfg):
        return P.Rotate(sim, f.angle, cfg, point_fn=object_point(f), tilt=self.tilt)
