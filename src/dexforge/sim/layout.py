"""Index layout of one scene: where the robot, its fingertips and every object live in a compiled model.

The batched simulator only needs integer indices, so it works from a :class:`SimLayout` rather than from
the scene builder's :class:`~dexforge.scene.builder.BuiltScene` directly; :func:`layout_from_built` fills it
from a built scene and :func:`adroit_door_layout` from gymnasium-robotics' Adroit door model (benchmarks).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from dexforge.assets.robots.base import CONTACT_GROUPS
from dexforge.errors import AssetError


@dataclass
class JointLayout:
    """An internal joint of an articulated or functional object."""

    name: str
    """Unprefixed joint name (as in the object's ``ObjectInfo.joints``)."""
    qpos_adr: int
    """Address in qpos."""
    dof_adr: int
    """Address in qvel."""
    range: np.ndarray  # [2]
    """Joint limits (rad or m)."""
    handle_body_id: int | None = None
    """Body id of the handle link used to move the joint, or None."""


@dataclass
class ObjectLayout:
    """One object of the scene."""

    name: str
    """Object name (scene YAML ``objects[i].name``)."""
    body_id: int
    """Root body id; its frame is the object's origin."""
    free_qpos_adr: int | None = None
    """qpos address of the free joint (pos 3 + quat 4) or None for fixed objects."""
    free_dof_adr: int | None = None
    """qvel address of the free joint (lin 3 + ang 3) or None."""
    geom_ids: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))  # [G]
    """Every geom of the object's subtree."""
    body_ids: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))  # [B]
    """Every body of the object's subtree."""
    joints: dict[str, JointLayout] = field(default_factory=dict)
    """Internal joints by unprefixed name."""
    site_ids: dict[str, int] = field(default_factory=dict)
    """Functional site key -> site id."""
    activation: tuple[int, float, float] | None = None
    """(qpos address, threshold, rest) of the activation joint of a functional object, or None."""


@dataclass
class SimLayout:
    """Everything the batched simulator indexes, for one compiled model."""

    robot_joints: tuple[str, ...]
    """Controllable robot joint names in actuator order (J of them)."""
    qpos_adr: np.ndarray  # [J]
    dof_adr: np.ndarray  # [J]
    joint_ids: np.ndarray  # [J]
    actuator_ids: np.ndarray  # [J]
    joint_range: np.ndarray  # [J, 2] (+-inf where unlimited)
    home_qpos: np.ndarray  # [J] initial robot pose
    groups: dict[str, np.ndarray]
    """Joint group (``arm``, ``hand``, ``thumb``, ``index``, ..., ``wrist_lift``) -> indices into the J joints."""
    fingers: tuple[str, ...]
    """Finger names of the fingertip sites, in order (subset of thumb, index, middle, ring, little)."""
    fingertip_site_ids: np.ndarray  # [F]
    palm_site_id: int
    ee_site_id: int
    contact_bodies: dict[str, np.ndarray]
    """Contact group (th, ff, mf, rf, lf, palm) -> robot body ids (empty where the hand lacks the group)."""
    robot_root_body: int
    """Root body of the robot subtree (for robot-object penetration)."""
    init_qpos: np.ndarray  # [nq]
    init_ctrl: np.ndarray  # [nu]
    objects: dict[str, ObjectLayout] = field(default_factory=dict)
    init_key: int = -1
    """Keyframe id holding the initial state, or -1 to start from qpos0 overwritten by ``init_qpos``."""
    floating: bool = False
    """True when the 'arm' group is a floating hand base instead of an arm."""

    @property
    def num_joints(self) -> int:
        return len(self.robot_joints)


def layout_from_built(built) -> SimLayout:
    """Fill a :class:`SimLayout` from a :class:`~dexforge.scene.builder.BuiltScene`."""
    m = built.model
    r = built.robot
    info = r.info
    contact_bodies = {
        g: np.unique(m.geom_bodyid[np.asarray(r.contact_geoms.get(g, []), dtype=np.int64)]).astype(np.int64)
        for g in CONTACT_GROUPS
    }
    objects: dict[str, ObjectLayout] = {}
    for name, o in built.objects.items():
        joints = {
            jn: JointLayout(
                name=jn,
                qpos_adr=int(j.qpos_adr),
                dof_adr=int(j.dof_adr),
                range=np.asarray(j.range, dtype=float),
                handle_body_id=j.handle_body_id,
            )
            for jn, j in o.joints.items()
        }
        objects[name] = ObjectLayout(
            name=name,
            body_id=int(o.body_id),
            free_qpos_adr=o.free_qpos_adr,
            free_dof_adr=o.free_dof_adr,
            geom_ids=np.asarray(o.geom_ids, dtype=np.int64),
            body_ids=np.asarray(getattr(o, "body_ids", [o.body_id]), dtype=np.int64),
            joints=joints,
            site_ids=dict(o.site_ids),
            activation=o.activation,
        )
    key = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "init")
    root = int(np.min(r.body_ids)) if len(getattr(r, "body_ids", [])) else int(m.site_bodyid[r.palm_site_id])
    return SimLayout(
        robot_joints=tuple(info.joints),
        qpos_adr=np.asarray(r.qpos_adr, dtype=np.int64),
        dof_adr=np.asarray(r.dof_adr, dtype=np.int64),
        joint_ids=np.asarray(r.joint_ids, dtype=np.int64),
        actuator_ids=np.asarray(r.actuator_ids, dtype=np.int64),
        joint_range=np.asarray(r.joint_range, dtype=float),
        home_qpos=np.asarray(r.home_qpos, dtype=float),
        groups={g: np.asarray(ix, dtype=np.int64) for g, ix in r.group_index.items()},
        fingers=tuple(info.fingertip_sites),
        fingertip_site_ids=np.asarray(r.fingertip_site_ids, dtype=np.int64),
        palm_site_id=int(r.palm_site_id),
        ee_site_id=int(r.ee_site_id),
        contact_bodies=contact_bodies,
        robot_root_body=root,
        init_qpos=np.asarray(built.init_qpos, dtype=float).copy(),
        init_ctrl=np.asarray(built.init_ctrl, dtype=float).copy(),
        objects=objects,
        init_key=int(key),
        floating=bool(info.floating),
    )


def _ids(model: mujoco.MjModel, objtype, names) -> np.ndarray:
    out = []
    for n in names:
        i = mujoco.mj_name2id(model, objtype, n)
        if i < 0:
            raise AssetError(f"'{n}' not found in the model")
        out.append(i)
    return np.asarray(out, dtype=np.int64)


ADROIT_DOOR_XML = "envs/assets/adroit_hand/adroit_door.xml"
"""Path of the Adroit door model inside the installed ``gymnasium_robotics`` package."""


def adroit_door_path() -> str:
    """Absolute path of gymnasium-robotics' Adroit door MJCF (raises when the package is missing)."""
    import os

    from dexforge.errors import require

    gr = require("gymnasium_robotics", "all")
    return os.path.join(os.path.dirname(gr.__file__), ADROIT_DOOR_XML)


def adroit_door_layout(model: mujoco.MjModel) -> SimLayout:
    """Layout of gymnasium-robotics' ``adroit_door.xml`` (28 actuated joints, a door with a latch)."""
    J, B, S = mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_SITE
    act = np.arange(model.nu, dtype=np.int64)
    joint_ids = model.actuator_trnid[act, 0].astype(np.int64)
    names = tuple(model.joint(int(j)).name for j in joint_ids)
    rng = model.jnt_range[joint_ids].copy()

    def idx(prefixes):
        return np.asarray([i for i, n in enumerate(names) if n.startswith(prefixes)], dtype=np.int64)

    groups = {
        "arm": idx(("ARTz", "ARR")),
        "hand": idx(("WR", "FF", "MF", "RF", "LF", "TH")),
        "wrist_lift": idx(("ARTz",)),
        "thumb": idx(("TH",)),
        "index": idx(("FF",)),
        "middle": idx(("MF",)),
        "ring": idx(("RF",)),
        "little": idx(("LF",)),
    }
    bodies = {
        "th": ("thbase", "thproximal", "thhub", "thmiddle", "thdistal"),
        "ff": ("ffknuckle", "ffproximal", "ffmiddle", "ffdistal"),
        "mf": ("mfknuckle", "mfproximal", "mfmiddle", "mfdistal"),
        "rf": ("rfknuckle", "rfproximal", "rfmiddle", "rfdistal"),
        "lf": ("lfmetacarpal", "lfknuckle", "lfproximal", "lfmiddle", "lfdistal"),
        "palm": ("palm",),
    }
    door_bodies = _ids(model, B, ("frame", "door", "latch"))
    hinge = _ids(model, J, ("door_hinge",))[0]
    latch = _ids(model, J, ("latch",))[0]
    door = ObjectLayout(
        name="door",
        body_id=int(door_bodies[0]),
        geom_ids=np.flatnonzero(np.isin(model.geom_bodyid, door_bodies)).astype(np.int64),
        body_ids=door_bodies,
        joints={
            "hinge": JointLayout(
                "hinge",
                int(model.jnt_qposadr[hinge]),
                int(model.jnt_dofadr[hinge]),
                model.jnt_range[hinge].copy(),
                int(door_bodies[2]),
            ),
            "latch": JointLayout(
                "latch", int(model.jnt_qposadr[latch]), int(model.jnt_dofadr[latch]), model.jnt_range[latch].copy()
            ),
        },
        site_ids={"handle": int(_ids(model, S, ("S_handle",))[0])},
    )
    init_qpos = model.qpos0.copy()
    home = init_qpos[model.jnt_qposadr[joint_ids]].copy()
    return SimLayout(
        robot_joints=names,
        qpos_adr=model.jnt_qposadr[joint_ids].astype(np.int64),
        dof_adr=model.jnt_dofadr[joint_ids].astype(np.int64),
        joint_ids=joint_ids,
        actuator_ids=act,
        joint_range=rng,
        home_qpos=home,
        groups=groups,
        fingers=("thumb", "index", "middle", "ring", "little"),
        fingertip_site_ids=_ids(model, S, ("S_thtip", "S_fftip", "S_mftip", "S_rftip", "S_lftip")),
        palm_site_id=int(_ids(model, S, ("S_grasp",))[0]),
        ee_site_id=int(_ids(model, S, ("S_grasp",))[0]),
        contact_bodies={g: _ids(model, B, b) for g, b in bodies.items()},
        robot_root_body=int(_ids(model, B, ("forearm",))[0]),
        init_qpos=init_qpos,
        init_ctrl=np.clip(home, model.actuator_ctrlrange[:, 0], model.actuator_ctrlrange[:, 1]),
        objects={"door": door},
        floating=True,
    )
