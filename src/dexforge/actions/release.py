"""release: open the hand and let the object come to rest in/on the destination.

The prior drives the hand joints back to the scene's initial (open) targets; the arm holds.
"""

from __future__ import annotations

from dexforge.actions.base import Action, ActionConfig, StepContext, register
from dexforge.actions.codegen import CONTACT_N, dest_top
from dexforge.control import primitives as P

REST_SPEED = 0.05
"""Object speed (m/s) under which a released object counts as resting."""
REST_STEPS = 3
"""Consecutive control steps a released object must rest (not the top of a bounce)."""
HANDLE_OPEN_STEPS = 30
"""Control steps a let-go handle must stay untouched: the prior opens the hand over 25 steps, and a stage that
succeeded after 3 left the hand half closed (up to 0.53 rad from open on ``ur10e_shadow``), so the next
approach's final line stalled 4 cm above the rubik cube (store: approach 0/64)."""
RIM_CLEARANCE = 0.02
"""Metres above the destination's top under which a released object's origin counts as in/on it."""
IN_DEST = 0.06
"""Smallest horizontal distance (m) from the destination's origin counted as in/on it."""


@register
class Release(Action):
    name = "release"
    words = ("release", "let go", "open the hand")
    summary = "open the hand; the object rests in/on the destination"
    uses_dest = True
    obs_goal = True
    prior_moves_arm = False

    def default_config(self) -> ActionConfig:
        return ActionConfig(weights={"open_hand": 1.0, "no_touch": 1.0, "still": 0.5, "action": 0.01},
                            control_mode="hand", schedule_steps=35)

    def terms_source(self, f) -> str:
        o = repr(f.object)
        return (
            f"    v = torch.linalg.norm(env.object_linvel({o}), dim=-1)\n"
            "    return {'open_hand': torch.tanh(10 * tip_d), 'no_touch': 1 - n_touch / 5.0,\n"
            "            'still': 1 - torch.tanh(5 * v), 'action': act}\n"
        )

    def success_source(self, f) -> str:
        # no hand contact at all (palm included), fingers away, and the object resting (for REST_STEPS) in/on
        # the destination: an object flung past it, or still falling, is not released into it
        o = repr(f.object)
        out = ("    free = (cf <= " + str(CONTACT_N) + ").all(-1) & (tip_d > 0.05)\n"
               f"    rest = torch.linalg.norm(env.object_linvel({o}), dim=-1) < {REST_SPEED}\n")
        if f.dest is not None:
            out += (f"    dest = drawer_inside(env, {f.dest!r})\n"
                    f"    dxy = torch.linalg.norm(env.object_pos({o})[:, :2] - dest[:, :2], dim=-1)\n"
                    f"    rest = rest & (dxy < {max(f.distance, IN_DEST)})"
                    f" & (env.object_pos({o})[:, 2] - dest[:, 2] < {dest_top(f) + RIM_CLEARANCE:.4f})\n")
        hold = HANDLE_OPEN_STEPS if (f.dest is None and f.joint is not None) else REST_STEPS
        out += f"    ok = env.streak('released', free & rest) >= {hold}\n"
        # fell below the destination's base / off the table (it drops from where the hand held it)
        if f.dest is not None:
            out += f"    bad = bad | (env.object_pos({o})[:, 2] < env.object_pos({f.dest!r})[:, 2] - 0.05)\n"
        else:
            out += f"    bad = bad | (env.object_pos({o})[:, 2] < env.start_object_pos({o})[:, 2] - 0.3)\n"
        return out

    def prior(self, sim, rs, f, init_q, cfg):
        return P.Release(sim, init_q, cfg)

    def decompose(self, ctx: StepContext) -> dict:
        if ctx.articulated and not ctx.target:  # letting go of a handle
            return {"method": "RL", "control_joint": "hand",
                    "success": f"no fingertip touches the {ctx.word} handle"}
        where = f"in/on the {ctx.target.replace('_', ' ')}" if ctx.target else "on the table"
        return {"method": "RL", "control_joint": "hand",
                "success": f"the {ctx.word} rests {where} and no fingertip touches it"}
