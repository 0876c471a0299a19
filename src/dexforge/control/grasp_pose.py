"""Grasp poses: the palm pose that puts an object point (a handle, a free object's body) between the fingers
(:func:`grasp_pose`), the hand's finger and thumb directions at the scene's initial posture
(:func:`finger_frame`, :func:`thumb_dir`) and the geometric support of an object along a direction
(:func:`extent_along`). The approach and grasp actions, the feasibility check and the sweep prior read them.
"""

from __future__ import annotations

import mujoco
import numpy as np

FINGERS_TO_HINGE = -1.0
"""+1: grasp door handles with the fingers pointing toward the hinge; -1: away from it (default: on the
generated cabinet the arc then reached 1.21-1.44 rad vs 0.71-1.15 rad toward the hinge, docs/policy.md)."""


FREE_REACH = 0.4
"""Free objects: the object point sits this fraction of the finger length along the fingers from the palm
site, over the proximal phalanges (a power grasp: the fingers wrap around the object instead of pushing it
with their tips; 0.6 tipped the bottle, docs/policy.md)."""
FREE_GAP = -0.02
"""Free objects: metres between the object's surface (half its extent along the palm normal) and the palm
site (negative: the palm ends against the object, so finger forces push it onto the palm, not away)."""
FREE_MIN_PALM_Z = 0.06
"""Metres above the table top under which a top-down grasp pose of a free object is raised: on objects lower
than ~7 cm (a 5 cm block) the pose put the palm at 4 cm, the thumb and fingertips pressed on the table and the
final line stalled 20 degrees off the goal orientation (approach 0/8 on ``ur10e_shadow``; at 6 cm 2/2, exact)."""
FREE_GAP_TOP = -0.01
""":data:`FREE_GAP` of top grasps (palm normal within 45 deg of vertical): -0.02 pressed the apple enough to
fail the approach (0/8 in the bench)."""
FREE_THUMB_SHIFT = 0.03
"""Free objects: metres the palm moves away from its thumb side (palm -x), so the thumb opposes the
object's body instead of its edge (on the bottle: the thumb on the body, not on the shoulder)."""
SIDE_UP_REACH = 0.1
""":data:`FREE_REACH` of a side grasp turned thumb-up (LEAP: fingers horizontal, palm x along them). With 0.4 and
the 3 cm thumb shift (both along palm x here) the open thumb tip stood 14 cm from the water bottle's axis and
closed on nothing while the three fingers pushed the bottle over (pour on ``franka_leap``: grasp 0/16 prior
alone); with 0.1 and :data:`SIDE_UP_THUMB_SHIFT` the bottle sits at the palm's base, the open thumb tip 4.4 cm
from its axis (over its shoulder), and the chain approach / grasp / move / pour ran 16/16 (docs/actions.md)."""
SIDE_UP_THUMB_SHIFT = -0.02
""":data:`FREE_THUMB_SHIFT` of a side grasp turned thumb-up (metres along palm -x, the fingers' direction)."""
FREE_GRASP = {"thumb_lead": 10, "still_joints": ("LFJ4",), "close_steps": 40, "thumb_closure": 0.65}
""":class:`PrimitiveConfig` settings of free-object grasps (the priors apply them; door handles keep the
all-at-once synergy that the cabinet chain was measured with). Measured on randomized worlds (1.5 cm / 0.15 rad
object noise, 0.015 rad robot noise, docs/policy.md): ``close_steps`` 40 (2 s, thumb 10 steps ahead) instead of
25 (thumb 15 ahead): the faster closing knocked the bottle over or pushed it away in 8 of 16 worlds and lost the
apple in 9 of 16. ``thumb_closure`` 0.65: with the thumb closing as far as the fingers it pushed the bottle off
the palm (6.5 vs 5.3 cm out, leaning 13-15 deg, thumb 17 N vs fingers 6 N) and the bottle tipped out of the
frozen hand at the lift (bottle chain 16/32); at 0.65 27/32 (0.5: 19/32)."""


def _initial_palm_frame(sim) -> tuple[mujoco.MjData, np.ndarray]:
    """Kinematics of the scene's initial posture: the MjData and the palm site's rotation [3, 3]."""
    d = mujoco.MjData(sim.model)
    lay = sim.layout
    d.qpos[:] = sim.model.qpos0
    d.qpos[lay.qpos_adr] = lay.init_qpos[lay.qpos_adr]
    mujoco.mj_kinematics(sim.model, d)
    return d, d.site_xmat[lay.palm_site_id].reshape(3, 3)


def home_palm_pose(sim) -> tuple[np.ndarray, np.ndarray]:
    """Palm site pose (pos [3], quat [4]) at the scene's initial posture (no reset noise)."""
    d, rot = _initial_palm_frame(sim)
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(rot).reshape(9))
    return d.site_xpos[sim.layout.palm_site_id].copy(), q / np.linalg.norm(q)


def thumb_dir(sim) -> np.ndarray:
    """Unit thumb-tip direction [3] in the palm frame at the scene's initial posture, projected onto the palm
    plane (the side of the palm the thumb is on)."""
    lay = sim.layout
    d, rot = _initial_palm_frame(sim)
    v = (d.site_xpos[lay.fingertip_site_ids[0]] - d.site_xpos[lay.palm_site_id]) @ rot
    v[2] = 0.0
    return v / max(np.linalg.norm(v), 1e-9)


def finger_frame(sim) -> tuple[np.ndarray, float]:
    """Unit finger direction [3] in the palm frame (mean non-thumb fingertip at the scene's initial posture,
    projected onto the palm plane) and the mean fingertip distance from the palm site (m)."""
    lay = sim.layout
    d, rot = _initial_palm_frame(sim)
    tips = (d.site_xpos[lay.fingertip_site_ids[1:]] - d.site_xpos[lay.palm_site_id]) @ rot  # [F-1, 3]
    v = tips.mean(0)
    v[2] = 0.0
    return v / np.linalg.norm(v), float(np.linalg.norm(tips, axis=-1).mean())


def extent_along(model, data, geom_ids: np.ndarray, n: np.ndarray) -> tuple[float, float]:
    """(min, max) of the geoms' points projected on the unit direction ``n`` [3] (world): exact support of
    spheres, capsules, cylinders, boxes and meshes (its vertices); other types use their bounding box."""
    G = mujoco.mjtGeom
    lo, hi = np.inf, -np.inf
    for g in np.asarray(geom_ids, dtype=int):
        c = data.geom_xpos[g] @ n
        rot = data.geom_xmat[g].reshape(3, 3)
        ln = rot.T @ n  # [3] direction in the geom frame
        t, sz = model.geom_type[g], model.geom_size[g]
        if t == G.mjGEOM_SPHERE:
            h = sz[0]
        elif t in (G.mjGEOM_CAPSULE, G.mjGEOM_CYLINDER):
            ax = abs(ln[2])
            rad = sz[0] * (1.0 if t == G.mjGEOM_CAPSULE else np.sqrt(max(0.0, 1 - ax * ax)))
            h = sz[1] * ax + rad
        elif t == G.mjGEOM_BOX:
            h = float(np.abs(sz * ln).sum())
        elif t == G.mjGEOM_MESH and model.geom_dataid[g] >= 0:
            m = model.geom_dataid[g]
            v = model.mesh_vert[model.mesh_vertadr[m] : model.mesh_vertadr[m] + model.mesh_vertnum[m]]  # [V, 3]
            p = v @ ln
            lo, hi = min(lo, c + float(p.min())), max(hi, c + float(p.max()))
            continue
        else:
            h = float(np.abs(model.geom_aabb[g, 3:] * ln).sum())
        lo, hi = min(lo, c - h), max(hi, c + h)
    return float(lo), float(hi)


def grasp_pose(sim, world: int, target: dict, *, standoff: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Palm pose (pos [3], quat [4]) that puts the target's object point at the middle of the fingers, a
    finger's thickness out of the palm, ``standoff`` m further back along the palm normal (a pre-grasp).

    Handles of hinged doors: the palm faces the door (normal into it), fingers along the door away from its
    hinge side (:data:`FINGERS_TO_HINGE`), wrapping the bar. Drawer (slide) handles: the palm faces the front,
    fingers pointing **down** across the horizontal bar, the palm above it. The old rule (fingers away from the
    slide's anchor, which lies below the handle) put the ``franka_leap`` palm 10 cm under the handle, 3 cm
    above the table (every IK solution collided: "open the drawer" ``ik_failed``), and laid the
    ``ur10e_shadow`` fingers along the bar (the pull lost the handle: 0/64). Free objects: the orientation of the target's ``approach``.
    """
    from dexforge.control.targets import approach_frame, pose_variant, resolve_target_pose
    from dexforge.utils.quat import quat_to_mat

    data = sim.world_data(world)
    fdir, flen = finger_frame(sim)
    tgt = {k: v for k, v in target.items() if k != "offset"}
    centre, quat = resolve_target_pose(sim.scene, data, tgt)
    rot = quat_to_mat(quat)
    reach = 0.6 * flen
    depth, shift = 0.035, 0.0
    obj = sim.layout.objects.get(str(target.get("object")))
    if target.get("handle") not in (None, False) and obj is not None:
        jl = next(iter(j for j in obj.joints.values() if j.handle_body_id is not None))
        door = data.xmat[sim.model.body_parentid[jl.handle_body_id]].reshape(3, 3)
        hand_to_door = data.xpos[sim.model.body_parentid[jl.handle_body_id]] - centre
        normal = -door[:, 0]  # boards face their body's -x: the normal into the door is +x of the door
        normal = -normal if normal @ hand_to_door < 0 else normal
        jid = int(np.flatnonzero(sim.model.jnt_qposadr == jl.qpos_adr)[0])
        toward_hinge = data.xanchor[jid] - centre
        toward_hinge -= (toward_hinge @ normal) * normal
        frames = [approach_frame(normal, np.array([0.0, 0.0, z])) for z in (1.0, -1.0)]
        slide = sim.model.jnt_type[jid] == mujoco.mjtJoint.mjJNT_SLIDE
        if slide:  # fingers down across the bar: the palm above it (both robots' hands)
            side = np.cross(np.array([0.0, 0.0, 1.0]), normal)
            frames += [approach_frame(normal, s * side) for s in (1.0, -1.0)] if np.linalg.norm(side) > 1e-6 else []
            rot = min(frames, key=lambda r: float((r @ fdir)[2]))
        else:
            for rot in frames:
                if (rot @ fdir) @ toward_hinge * FINGERS_TO_HINGE > 0 or np.linalg.norm(toward_hinge) < 1e-6:
                    break
        rot = pose_variant(rot, float(target.get("yaw", 0.0)), float(target.get("pitch", 0.0)))
    else:
        turned = False
        if "quat" not in target and abs(rot[2, 2]) < 0.3 and abs((rot @ fdir)[2]) > 0.5:
            # side grasp whose fingers would point up or down (LEAP: fingers along the palm x axis): turn them
            # horizontal, around the standing object, with the thumb up (thumb down hit the table)
            thumb = thumb_dir(sim)
            turns = [rot @ np.array([[np.cos(y), -np.sin(y), 0.0], [np.sin(y), np.cos(y), 0.0], [0.0, 0.0, 1.0]])
                     for y in (np.pi / 2, -np.pi / 2)]
            rot = max(turns, key=lambda r: float((r @ thumb)[2]))
            turned = True
        size = 0.03
        if obj is not None and obj.geom_ids.size:
            from dexforge.control.targets import geoms_aabb

            lo, hi = geoms_aabb(sim.model, data, obj.geom_ids)
            centre = (lo + hi) / 2
            a, b = extent_along(sim.model, data, obj.geom_ids, rot[:, 2])
            size = 0.5 * (b - a)
            centre = centre + (0.5 * (a + b) - centre @ rot[:, 2]) * rot[:, 2]  # centred along the normal
        depth = size + (FREE_GAP_TOP if abs(rot[2, 2]) > 0.7 else FREE_GAP)
        reach = (SIDE_UP_REACH if turned else FREE_REACH) * flen
        shift = SIDE_UP_THUMB_SHIFT if turned else FREE_THUMB_SHIFT
    grip = rot @ np.array([fdir[0] * reach, fdir[1] * reach, depth])
    pos = centre - grip - standoff * rot[:, 2]
    pos = pos - shift * rot[:, 0]
    if target.get("handle") in (None, False) and rot[2, 2] < -0.7:  # top-down on a free object: table clearance
        floor = float(getattr(sim.scene, "table_top_z", 0.0)) + FREE_MIN_PALM_Z + standoff * float(-rot[2, 2])
        pos[2] = max(pos[2], floor)
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, rot.reshape(9))
    return pos, q / np.linalg.norm(q)
