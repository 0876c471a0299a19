"""grasp: close the fingers on the object (or its handle) without moving the arm.

The prior is the grasp synergy (:class:`~dexforge.control.primitives.Grasp`); on free objects the tuned
variant leads with the thumb and leaves the little finger's cupping joint still (``FREE_GRASP``:
closing all at once tipped the bottle, docs/policy.md). Success: the thumb and >= 2 fingers (or the parsed
count) touch, fingertips near, the object still, held for ``hold_s``. A drawer handle (a joint spanning at
most ``codegen.SLIDE_MAX_M``) may also be hooked: >= 3 fingers without the thumb (``ur10e_shadow``'s fingers
hang down over the bar, the thumb off it; from that hook the pull prior opened the drawer fully, 4/4 worlds).
"""

from __future__ import annotations

from dexforge.actions.base import Action, ActionConfig, StepContext, register
from dexforge.actions.codegen import CONTACT_N, SLIDE_MAX_M
from dexforge.actions.goals import object_point
from dexforge.control import primitives as P

SLIP_SPEED = 0.03
"""Object speed (m/s) under which a gripped object counts as not slipping (grasp success)."""
KNOCKED_AWAY = 0.15
"""Metres a free object may move from its start before the grasp counts as failed (knocked away)."""
THIN = 0.025
"""An object thinner than this (m) in some extent, or smaller than ``SMALL`` overall, gets a three-finger grasp."""
SMALL = 0.05


@register
class Grasp(Action):
    name = "grasp"
    words = ("grasp", "grab", "grip", "hold", "pick")
    summary = "close the fingers around the object or its handle (the arm holds still)"
    prior_moves_arm = False

    def default_config(self) -> ActionConfig:
        return ActionConfig(weights={"tips": 1.0, "palm": 0.3, "touch": 1.0, "moved": 1.0, "action": 0.01},
                            control_mode="hand", schedule_steps=60)

    def weights(self, f) -> dict[str, float]:
        w = dict(self.default_config().weights)
        if f.joint is not None:  # a handle moves with its joint: no penalty for moving it
            w["moved"] = 0.0
        return w

    def terms_source(self, f) -> str:
        o = repr(f.object)
        return (
            f"    moved = torch.linalg.norm(env.object_pos({o}) - env.start_object_pos({o}), dim=-1)\n"
            "    return {'tips': 1 - torch.tanh(10 * tip_d), 'palm': 1 - torch.tanh(10 * palm_d),\n"
            "            'touch': n_touch / 5.0, 'moved': -moved, 'action': act}\n"
        )

    def success_source(self, f) -> str:
        o = repr(f.object)
        fingers = max(min(f.min_contacts, 5) - 1, 2)
        hook = ""
        if f.joint is not None and f.joint_range and (f.joint_range[1] - f.joint_range[0]) <= SLIDE_MAX_M:
            # a drawer handle: fingers hooked over the bar hold it without the thumb (the pull opened it 100 %)
            hook = f" | (touch[:, 1:5].double().sum(-1) >= {fingers + 1})"
        out = (
            f"    touch = cf[:, :5] > {CONTACT_N}\n"
            f"    grip = ((touch[:, 0] & (touch[:, 1:5].double().sum(-1) >= {fingers})){hook}) & (tip_d < 0.1)\n"
            f"    still = torch.linalg.norm(env.object_linvel({o}), dim=-1) < {SLIP_SPEED}\n"
            f"    ok = env.streak('grasp_hold', grip & still) >= max(1, round({max(f.hold_s, 0.0)} / env.dt))\n"
        )
        if f.joint is None:
            out += (f"    bad = bad | (torch.linalg.norm(env.object_pos({o}) - env.start_object_pos({o}), dim=-1)"
                    f" > {KNOCKED_AWAY})\n")
        return out

    def prior(self, sim, rs, f, init_q, cfg):
        if f.joint is None:  # free object: thumb first, no little-finger cupping
            cfg = P.PrimitiveConfig(**{**cfg.__dict__, **P.FREE_GRASP})
        return P.Grasp(sim, object_point(f), cfg)

    def generic_prior(self, sim, rs, f, init_q, cfg):
        return P.Grasp(sim, object_point(f), cfg)

    def control_mode(self, ctx: StepContext) -> str:
        thin = min(ctx.size) < THIN or max(ctx.size) < SMALL
        return "three_finger" if thin and ctx.n_fingers >= 3 else "hand"

    def decompose(self, ctx: StepContext) -> dict:
        handle = " handle" if ctx.joints and ctx.info.get("kind") != "functional" else ""
        return {"method": "RL", "control_joint": self.control_mode(ctx),
                "success": f"at least three fingertips touch the {ctx.word}{handle} and it does not slip for 0.5 s"}
