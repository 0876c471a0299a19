"""Shared by open, close and pull (of an articulated part): drive the stage joint through its range.

Reward: fingertips and palm near the handle, touch, and the joint's progress toward the goal side of its
range. The prior moves the palm along the handle's arc (:class:`~dexforge.control.primitives.Articulate`),
aiming ``OVERSHOOT`` of the range past the success fraction (the handle lags the palm).
"""

from __future__ import annotations

from dexforge.actions.base import Action, ActionConfig
from dexforge.actions.codegen import joint_progress
from dexforge.actions.goals import object_point
from dexforge.control import primitives as P

OVERSHOOT = 0.4
"""Fraction of the joint range past the success fraction that the tuned prior drives toward."""
ARC_STEPS = 120
"""Control steps of the tuned prior's arc (the default palm move takes 60)."""


class ArticulateAction(Action):
    """Base of open / close: ``closing`` says which end of the range is the goal."""

    closing = False

    def default_config(self) -> ActionConfig:
        return ActionConfig(weights={"tips": 0.5, "palm": 0.5, "touch": 0.5, "progress": 5.0, "action": 0.01},
                            schedule_steps=140)

    def terms_source(self, f) -> str:
        return (
            f"    prog = {joint_progress(f)}.clamp(0, 1)\n"
            + ("    prog = 1 - prog\n" if self.closing else "")
            + "    return {'tips': 1 - torch.tanh(10 * tip_d), 'palm': 1 - torch.tanh(10 * palm_d),\n"
            "            'touch': n_touch / 5.0, 'progress': prog, 'action': act}\n"
        )

    def success_source(self, f) -> str:
        op = "<=" if self.closing else ">="
        return f"    prog = {joint_progress(f)}\n    ok = prog {op} {f.open_fraction}\n"

    def goal_q(self, f) -> float:
        """Joint value (rad / m) the tuned prior drives toward (within the range)."""
        lo, hi = f.joint_range or (0.0, 1.0)
        if not self.closing:
            return float(min(hi, lo + max(f.open_fraction, 0.0) * (hi - lo) + OVERSHOOT * (hi - lo)))
        return float(max(lo, lo + min(f.open_fraction, 1.0) * (hi - lo) - OVERSHOOT * (hi - lo)))

    def prior(self, sim, rs, f, init_q, cfg):
        return P.Articulate(sim, f.object, f.joint, None, P.PrimitiveConfig(**{**cfg.__dict__, "move_steps": ARC_STEPS}),
                            point_fn=object_point(f), goal_q=self.goal_q(f))

    def generic_prior(self, sim, rs, f, init_q, cfg):
        lo, hi = f.joint_range or (0.0, 1.0)
        return P.Articulate(sim, f.object, f.joint, None, cfg, point_fn=object_point(f),
                            goal_q=float(lo if self.closing else hi))
