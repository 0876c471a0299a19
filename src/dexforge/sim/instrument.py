"""Add what the batched state API reads to a scene's spec: contact sensors and joint-freezing equalities.

* ``contact`` sensors (net force, world frame) between each finger group and each object: one on the
  group's subtree when the group is exactly one body's subtree (a finger chain), else one per body,
  summed per group at read time;
* one ``contact`` sensor (minimum distance) per object between the robot subtree and the object subtree,
  for penetration depth;
* one ``framequat`` sensor per fingertip site, the palm site and the EE site (orientations without a
  Python-side matrix conversion);
* one inactive ``joint`` equality per controllable robot joint; freezing a joint activates its equality at
  the joint's value (per world), so frozen joints hold regardless of actuator gains.

Only sensors and equalities are added, so body/geom/joint/site/actuator ids do not change.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from dexforge.assets.robots.base import CONTACT_GROUPS
from dexforge.sim.layout import SimLayout

_FORCE = 1 << int(mujoco.mjtConDataField.mjCONDATA_FORCE)
_DIST = 1 << int(mujoco.mjtConDataField.mjCONDATA_DIST)
_REDUCE_MINDIST = 1
_REDUCE_NETFORCE = 3

FREEZE_SOLREF = (0.001, 1.0)
"""Equality solref for frozen joints; a timeconst below 2 timesteps is raised to 2 timesteps by MuJoCo: the stiffest stable setting."""
FREEZE_SOLIMP = (0.9999, 0.9999, 0.001, 0.5, 2.0)


@dataclass
class SensorMap:
    """Where the added sensors live in ``sensordata``."""

    force_adr: np.ndarray  # [O, K] start of the 3-vector net force of sensor k (a body or subtree) on object o
    force_group: np.ndarray  # [K] contact group index (0..5) of force sensor k
    dist_adr: np.ndarray  # [O] min-distance sensor of robot vs object o
    tip_quat_adr: np.ndarray  # [F] framequat of fingertip site f (4 values)
    palm_quat_adr: int
    ee_quat_adr: int
    eq_ids: np.ndarray  # [J] equality id freezing robot joint j
    object_names: tuple[str, ...]


def instrument(spec: mujoco.MjSpec, model: mujoco.MjModel, layout: SimLayout) -> tuple[mujoco.MjModel, SensorMap]:
    """Compile a copy of ``spec`` (whose compiled model is ``model``) with the sensors and equalities added."""
    spec = spec.copy()
    base_sensors = model.nsensor
    base_eq = model.neq
    Obj, Sens = mujoco.mjtObj, mujoco.mjtSensor

    # per group: one subtree sensor when the group is exactly one body's subtree, else one per body
    sources: list[tuple[int, int]] = []  # (objtype, body id)
    groups: list[int] = []
    for g, name in enumerate(CONTACT_GROUPS):
        members = [int(b) for b in layout.contact_bodies.get(name, np.zeros(0, np.int64))]
        root = _subtree_root(model, members)
        if root is not None and len(members) > 1:
            sources.append((int(Obj.mjOBJ_XBODY), root))
            groups.append(g)
        else:
            for b in members:
                sources.append((int(Obj.mjOBJ_BODY), b))
                groups.append(g)
    names = tuple(layout.objects)
    n_added = 0
    for oname in names:
        obj = layout.objects[oname]
        ref = model.body(obj.body_id).name
        for objtype, b in sources:
            spec.add_sensor(
                name=f"dexforge/force/{oname}/{n_added}",
                type=Sens.mjSENS_CONTACT,
                objtype=mujoco.mjtObj(objtype),
                objname=model.body(b).name,
                reftype=Obj.mjOBJ_XBODY,
                refname=ref,
                intprm=[_FORCE, _REDUCE_NETFORCE, 1],
            )
            n_added += 1
        spec.add_sensor(
            name=f"dexforge/dist/{oname}",
            type=Sens.mjSENS_CONTACT,
            objtype=Obj.mjOBJ_XBODY,
            objname=model.body(layout.robot_root_body).name,
            reftype=Obj.mjOBJ_XBODY,
            refname=ref,
            intprm=[_DIST, _REDUCE_MINDIST, 1],
        )
    quat_sites = [*layout.fingertip_site_ids.tolist(), layout.palm_site_id, layout.ee_site_id]
    for k, site in enumerate(quat_sites):
        spec.add_sensor(
            name=f"dexforge/quat/{k}",
            type=Sens.mjSENS_FRAMEQUAT,
            objtype=Obj.mjOBJ_SITE,
            objname=model.site(int(site)).name,
        )
    for j in layout.joint_ids:
        spec.add_equality(
            name=f"dexforge/freeze/{model.joint(int(j)).name}",
            type=mujoco.mjtEq.mjEQ_JOINT,
            objtype=Obj.mjOBJ_JOINT,
            name1=model.joint(int(j)).name,
            active=False,
            solref=list(FREEZE_SOLREF),
            solimp=list(FREEZE_SOLIMP),
        )
    new = spec.compile()
    if new.nbody != model.nbody or new.njnt != model.njnt or new.nsite != model.nsite or new.ngeom != model.ngeom:
        raise RuntimeError("instrumenting the scene changed its element ids")  # pragma: no cover - invariant

    K = len(sources)
    force_adr = np.zeros((len(names), K), dtype=np.int64)
    dist_adr = np.zeros(len(names), dtype=np.int64)
    s = base_sensors
    for o in range(len(names)):
        for k in range(K):
            force_adr[o, k] = new.sensor_adr[s]
            s += 1
        dist_adr[o] = new.sensor_adr[s]
        s += 1
    quat_adr = np.asarray(new.sensor_adr[s : s + len(quat_sites)], dtype=np.int64)
    eq_ids = np.arange(base_eq, base_eq + len(layout.joint_ids), dtype=np.int64)
    return new, SensorMap(
        force_adr=force_adr,
        force_group=np.asarray(groups, dtype=np.int64),
        dist_adr=dist_adr,
        tip_quat_adr=quat_adr[:-2],
        palm_quat_adr=int(quat_adr[-2]),
        ee_quat_adr=int(quat_adr[-1]),
        eq_ids=eq_ids,
        object_names=names,
    )


def _subtree_root(model: mujoco.MjModel, members: list[int]) -> int | None:
    """The member whose subtree is exactly ``members``, or None."""
    if not members:
        return None
    want = set(members)
    parent = model.body_parentid
    for r in members:
        sub = {r}
        for b in range(r + 1, model.nbody):  # children come after parents in MuJoCo's body order
            if int(parent[b]) in sub:
                sub.add(b)
        if sub == want:
            return r
    return None
