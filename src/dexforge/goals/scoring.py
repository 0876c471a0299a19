"""Goal-pose candidates: the geometry of one candidate placement and the offline geometric score.

A candidate is a world pose of the tool. :func:`candidate_geometry` measures what a scorer needs at that
pose (scratch ``MjData``, ``mj_forward``): the effect point and functional axis in the world, the distance to
the goal location, the cosine between the functional axis and the direction to the target's surface point,
the tool's penetration into the table and into other objects, and its tilt from upright.

:func:`geometric_score` (the ``goal_score`` responder of the heuristic backend) combines them:

    score = exp(-dist / dist_scale) * ((1 + max(cos_aim, 0)) / 2) ** aim_power
            * exp(-tilt / tilt_scale) [upright tools only]
            * 0 if table penetration > pen_tol or object penetration > pen_tol
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import mujoco
import numpy as np

from dexforge.utils.quat import quat_angle, quat_rotate


@dataclass(frozen=True)
class ScoreWeights:
    """Parameters of the geometric goal score."""

    dist_scale: float = 0.04
    """Metres: the distance term is exp(-dist / dist_scale)."""
    aim_power: float = 4.0
    """Exponent of the aim term ((1 + cos) / 2)."""
    tilt_scale: float = 0.6
    """Radians: uprightness term exp(-tilt / tilt_scale) for tools marked upright."""
    pen_tol: float = 0.002
    """Metres of penetration (table or objects) above which a candidate scores 0."""
    clearance_scale: float = 0.0
    """Metres: with > 0 the score is multiplied by 1 - exp(-clearance / clearance_scale), clearance = the
    tool's distance to the table. A pose that grazes the table leaves no margin for the tool shifting in
    the hand on the way there (measured on the air duster: its 41-degree goal put the can's rim 1.5 cm
    above the table and the carried can hit it). 0: off."""
    rotation_scale: float = 0.0
    """Radians: with > 0 the score is multiplied by exp(-rotation / rotation_scale), rotation = the angle
    between the candidate's orientation and the tool's current one (a stand-in for what a user's scorer
    also judges: how hard the pose is to reach and hold). 0: off."""

    def as_dict(self) -> dict:
        return asdict(self)


def geometric_score(c: dict, weights: dict) -> tuple[float, str]:
    """Score in [0, 1] and a one-line description of a candidate's geometry dict."""
    w = ScoreWeights(**weights)
    if c["table_penetration"] > w.pen_tol or c["object_penetration"] > w.pen_tol:
        where = "the table" if c["table_penetration"] > w.pen_tol else "another object"
        return 0.0, f"penetrates {where}"
    s = float(np.exp(-c["distance"] / w.dist_scale)) * ((1 + max(c["cos_aim"], 0.0)) / 2) ** w.aim_power
    if c["upright_required"]:
        s *= float(np.exp(-c["tilt"] / w.tilt_scale))
    if w.rotation_scale > 0:
        s *= float(np.exp(-c.get("rotation", 0.0) / w.rotation_scale))
    if w.clearance_scale > 0:
        s *= 1.0 - float(np.exp(-max(c.get("table_clearance", 1.0), 0.0) / w.clearance_scale))
    aim = "aimed at the target" if c["cos_aim"] > 0.9 else "not aimed at the target"
    return s, f"effect point {100 * c['distance']:.1f} cm from the goal, {aim}, tilted {np.degrees(c['tilt']):.0f} deg"


@dataclass(frozen=True)
class GoalContext:
    """What a goal search needs to know about the task (world frame unless said otherwise)."""

    p_eff_obj: np.ndarray  # [3] effect point, tool frame
    axis_obj: np.ndarray  # [3] functional axis, tool frame
    goal: np.ndarray  # [3] where the effect point should be
    aim: np.ndarray  # [3] the target surface point the axis should point at
    upright: bool
    """The tool must stay upright (bottles, cans)."""
    start_pos: np.ndarray  # [3] tool pose now
    start_quat: np.ndarray  # [4]


def candidate_geometry(built, data: mujoco.MjData, tool: str, ctx: GoalContext, pos, quat) -> dict:
    """Set tool ``tool`` of ``data`` (scratch) to (pos, quat), forward, and measure the candidate."""
    obj = built.object(tool)
    a = obj.free_qpos_adr
    data.qpos[a : a + 3] = pos
    data.qpos[a + 3 : a + 7] = quat
    mujoco.mj_forward(built.model, data)
    p_eff = np.asarray(pos) + quat_rotate(np.asarray(quat), ctx.p_eff_obj)
    axis = quat_rotate(np.asarray(quat), ctx.axis_obj)
    to = ctx.aim - p_eff
    cos_aim = float(axis @ to / max(np.linalg.norm(to), 1e-9))
    up = quat_rotate(np.asarray(quat), np.array([0.0, 0.0, 1.0]))
    tilt = float(np.arccos(np.clip(up[2], -1, 1)))
    tool_geoms = set(obj.geom_ids.tolist())
    robot = set(built.robot.geom_ids.tolist())
    table, obj_pen = 0.0, 0.0
    lowest = float("inf")
    for i in range(data.ncon):
        con = data.contact[i]
        g1, g2 = int(con.geom1), int(con.geom2)
        if (g1 in tool_geoms) == (g2 in tool_geoms):
            continue
        other = g2 if g1 in tool_geoms else g1
        if other in robot:
            continue
        pen = max(-float(con.dist), 0.0)
        if other == built.table_geom_id or other == built.floor_geom_id:
            table = max(table, pen)
        else:
            obj_pen = max(obj_pen, pen)
    for g in tool_geoms:  # below the table top with no contact reported (deep inside): count the depth
        lowest = min(lowest, float(data.geom_xpos[g][2] - built.model.geom_rbound[g]))
    if lowest < built.table_top_z - 0.05:
        table = max(table, built.table_top_z - lowest)
    ft = np.zeros(6)
    clearance = min(float(mujoco.mj_geomDistance(built.model, data, int(g), int(built.table_geom_id), 0.5, ft))
                    for g in tool_geoms if built.model.geom_contype[g] or built.model.geom_conaffinity[g])
    return {"distance": float(np.linalg.norm(p_eff - ctx.goal)), "cos_aim": cos_aim, "tilt": tilt,
            "table_penetration": table, "object_penetration": obj_pen, "table_clearance": clearance,
            "rotation": float(quat_angle(np.asarray(quat, float), np.asarray(ctx.start_quat, float))), "upright_required": bool(ctx.upright),
            "effect_point": p_eff.round(4).tolist(), "axis": axis.round(4).tolist()}


__all__ = ["GoalContext", "ScoreWeights", "candidate_geometry", "geometric_score"]
