"""release: open the hand and let the object come to rest in/on the destination.

The prior drives the hand joints back to the scene's initial (open) targets; the arm holds. Onto a flat
support (:func:`~dexforge.actions.move.flat_support`: the book) the prior is
:class:`~dexforge.control.primitives.SetDown` instead: the palm lowers the object to :data:`SET_DOWN_CLEARANCE`
above the support's top, the hand opens, the open hand rises; into a drawer (a destination with a slide joint)
the same, lowered onto the drawer's bottom (:func:`support_drop`). Such a stage runs in control mode ``both``.
"""

from __future__ import annotations

import numpy as np

from dexforge.actions.base import Action, ActionConfig, StepContext, register
from dexforge.actions.codegen import CONTACT_N, dest_top
from dexforge.actions.move import flat_support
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
SET_DOWN_CLEARANCE = 0.01
"""Metres between the held object's bottom and a flat support's top where :class:`~dexforge.control.primitives.
SetDown` stops lowering (the carry ends 7 cm above it)."""


def side_lift(f) -> float:
    """Metres an object's origin (its bottom) rises when it rests on its side: half its larger horizontal extent.
    The ur10e_shadow grasp turns the block 90 deg; set down on the book its origin was 5.5 cm above the book's
    base, over the 5 cm (book top + :data:`RIM_CLEARANCE`) the test allowed (stack release 0/16 resting)."""
    return 0.5 * max(float(f.object_size[0]), float(f.object_size[1])) if f.object_size else 0.0


def dest_info(scene_config, name: str | None) -> dict | None:
    """The library entry of scene object ``name`` as the decomposer sees it (``container``, ``size_m`` scaled)."""
    if name is None:
        return None
    try:
        from dexforge.assets.objects import OBJECTS

        oc = scene_config.object(name)
        info = OBJECTS.get(oc.asset).info
    except Exception:  # noqa: BLE001 - an unknown asset has no entry
        return None
    size = [float(v) * float(oc.scale) for v in info.size] if info.size is not None else None
    return {"container": bool(getattr(info, "container", False)), "size_m": size}


def slide_dest(sim, name: str | None) -> bool:
    """Scene object ``name`` has a slide joint (a drawer: the object goes into its open part)."""
    if name is None or name not in sim.layout.objects:
        return False
    import mujoco

    adr = [j.qpos_adr for j in sim.layout.objects[name].joints.values()]
    types = sim.model.jnt_type[np.isin(sim.model.jnt_qposadr, adr)]
    return bool((types == mujoco.mjtJoint.mjJNT_SLIDE).any())


def support_drop(obj: str):
    """``sim -> [N]``: metres the palm lowers so the held object's lowest point ends :data:`SET_DOWN_CLEARANCE`
    above the first surface under the middle of its bottom (a ray straight down, the object itself excluded):
    the drawer's bottom board, 19 cm under the carry height (set down there, the LEAP hand no longer flings the
    rubik cube out of the drawer's open part)."""
    import mujoco

    from dexforge.control.targets import geoms_aabb

    def fn(sim):
        out = np.zeros(sim.num_envs)
        lay = sim.layout.objects[obj]
        for w in range(sim.num_envs):
            d = sim.world_data(w)
            lo, hi = geoms_aabb(sim.model, d, lay.geom_ids)
            pnt = np.array([0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), lo[2] - 1e-3])
            gid = np.zeros(1, dtype=np.int32)
            dist = mujoco.mj_ray(sim.model, d, pnt, np.array([0.0, 0.0, -1.0]), None, 1, int(lay.body_id), gid)
            out[w] = (dist + 1e-3 - SET_DOWN_CLEARANCE) if dist >= 0 else 0.0  # the ray starts 1 mm under it
        return out

    return fn


def set_down_drop(obj: str, dest: str, dest_height: float):
    """``sim -> [N]``: metres the palm lowers so the held object's bottom (its origin) ends
    :data:`SET_DOWN_CLEARANCE` above the support's top (its origin + ``dest_height``)."""

    def fn(sim):
        return sim.object_pos(obj)[:, 2] - (sim.object_pos(dest)[:, 2] + dest_height) - SET_DOWN_CLEARANCE

    return fn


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
                    f" & (env.object_pos({o})[:, 2] - dest[:, 2] < {dest_top(f) + RIM_CLEARANCE + side_lift(f):.4f})\n")
        hold = HANDLE_OPEN_STEPS if (f.dest is None and f.joint is not None) else REST_STEPS
        out += f"    ok = env.streak('released', free & rest) >= {hold}\n"
        # fell below the destination's base / off the table (it drops from where the hand held it)
        if f.dest is not None:
            out += f"    bad = bad | (env.object_pos({o})[:, 2] < env.object_pos({f.dest!r})[:, 2] - 0.05)\n"
        else:
            out += f"    bad = bad | (env.object_pos({o})[:, 2] < env.start_object_pos({o})[:, 2] - 0.3)\n"
        return out

    def prior(self, sim, rs, f, init_q, cfg):
        info = dest_info(sim.scene.config, f.dest) if f.dest is not None and f.object is not None else None
        if flat_support(info):
            return P.SetDown(sim, init_q, set_down_drop(f.object, f.dest, float(info["size_m"][2])), cfg)
        if f.object is not None and slide_dest(sim, f.dest):
            return P.SetDown(sim, init_q, support_drop(f.object), cfg, max_drop=0.3)
        return P.Release(sim, init_q, cfg)

    def decompose(self, ctx: StepContext) -> dict:
        if ctx.articulated and not ctx.target:  # letting go of a handle
            return {"method": "RL", "control_joint": "hand",
                    "success": f"no fingertip touches the {ctx.word} handle"}
        where = f"in/on the {ctx.target.replace('_', ' ')}" if ctx.target else "on the table"
        info = ctx.target_info or {}
        drawer = any(j.get("type") == "slide" for j in info.get("articulated_joints") or [])
        return {"method": "RL", "control_joint": "both" if (flat_support(info) or drawer) else "hand",
                "success": f"the {ctx.word} rests {where} and no fingertip touches it"}
