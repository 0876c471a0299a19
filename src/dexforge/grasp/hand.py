"""The floating LEAP hand next to one functional object, compiled once per object and reused.

The model is the LEAP hand (``assets.robots.leap.leap_part``, the same links and pads as every other
LEAP model) on a free joint, plus the object (``assets.objects`` builder) fixed at the world origin in its
rest pose. Geometry queries use MuJoCo's own collision code on the object's collision geoms:

* **fingertip distance** — ``mj_geomDistance`` from a point (a 0.1 mm sphere at the centre of each
  distal pad capsule, no collision flags) to every collision geom of the object; the pad touches the
  surface when that distance equals the pad radius. The nearest-point pair gives the contact point and the
  outward surface normal; the normal's derivative (the distance field's Hessian) is a central difference
  of the normal over the nearest geom.
* **penetration** — ``mj_collision`` with a 4 mm margin: signed distances of every hand geom against the
  object (and the support plane z = 0 when ``table=True``) and against the links of the *other* fingers (palm/finger and same-finger overlaps are part of
  the LEAP model's simplified shapes and are ignored).

The decision vector is ``x = (dp [3], dr [3], joints [16])``: hand translation (world, m) and rotation
vector (hand frame, rad) relative to a reference pose, then the 16 joints in ``leap.HAND_JOINTS`` order.
Gradients use ``mj_jac`` columns of the free joint (linear in world, angular in the body frame) times the
right Jacobian of SO(3), so they are exact for any ``dr``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import mujoco
import numpy as np

from dexforge.assets.objects import get_object
from dexforge.assets.objects.base import BuildRequest, ObjectInfo
from dexforge.assets.robots._mjcf import to_spec
from dexforge.assets.robots.leap import HAND_JOINTS, JOINTS_BY_FINGER, ROOT_BODY, leap_part
from dexforge.errors import AssetError
from dexforge.grasp.metric import skew

FINGER_ORDER = ("thumb", "index", "middle", "ring")
"""Contact order (contract of this package): finger k's pad is contact k."""
_PAD_PREFIX = {"thumb": "th", "index": "if", "middle": "mf", "ring": "rf"}
OBJ_PREFIX = "obj/"
FREE_JOINT = "hand_free"
TABLE_GEOM = "support_plane"
NX = 22
"""Decision-vector length: 3 translation + 3 rotation + 16 joints."""
IX_POS = slice(0, 3)
IX_ROT = slice(3, 6)
IX_JOINTS = slice(6, 22)
PROBE_RADIUS = 1e-4
"""Radius (m) of the point spheres at the pad centres."""
COLLISION_MARGIN = 0.004
"""mj_collision margin (m): contacts closer than this are reported (the constraint sees them coming)."""
HESSIAN_STEP = 1e-3
"""Central-difference step (m) of the surface normal."""


def so3_exp(r: np.ndarray) -> np.ndarray:
    """Rotation vector [3] -> quaternion [4] (w, x, y, z)."""
    th = float(np.sqrt(r @ r))
    if th < 1e-12:
        return np.array([1.0, 0.5 * r[0], 0.5 * r[1], 0.5 * r[2]])
    s = np.sin(th / 2) / th
    return np.array([np.cos(th / 2), s * r[0], s * r[1], s * r[2]])


def so3_right_jacobian(r: np.ndarray) -> np.ndarray:
    """J_r(r) [3, 3]: body angular velocity = J_r(r) dr/dt for R = R0 exp(r)."""
    th = float(np.linalg.norm(r))
    K = skew(r)
    if th < 1e-6:
        return np.eye(3) - 0.5 * K
    return np.eye(3) - (1 - np.cos(th)) / th**2 * K + (th - np.sin(th)) / th**3 * (K @ K)


@dataclass
class Contacts:
    """Fingertip pad state at one x, finger order :data:`FINGER_ORDER`."""

    centre: np.ndarray  # [4, 3] pad centres (world)
    dist: np.ndarray  # [4] centre-to-surface signed distance minus the pad radius (0 = touching)
    point: np.ndarray  # [4, 3] nearest surface points (the contact points)
    normal: np.ndarray  # [4, 3] outward surface normals at the contact points
    pad_dir: np.ndarray  # [4, 3] pad facing directions (world)
    jac_centre: np.ndarray  # [4, 3, NX] d centre / dx
    jac_point: np.ndarray  # [4, 3, NX] d point / dx
    jac_normal: np.ndarray  # [4, 3, NX] d normal / dx
    jac_pad_dir: np.ndarray  # [4, 3, NX] d pad_dir / dx


class HandObject:
    """One compiled hand + object model with a reusable ``MjData``.

    Args:
        object_id: a registry id (``functional/spray_bottle``); its collision geoms are the surface.
        table: add the support plane z = 0 the object stands on as an obstacle (never a contact surface).
    """

    def __init__(self, object_id: str, table: bool = False):
        asset = get_object(object_id)
        self.object_id = object_id
        self.table = bool(table)
        self.info: ObjectInfo = asset.resolved_info(BuildRequest())
        spec = to_spec(leap_part())
        spec.body(ROOT_BODY).add_freejoint(name=FREE_JOINT)
        probe_model = spec.compile()
        self.pad_radius = np.zeros(4)
        for k, f in enumerate(FINGER_ORDER):
            g = probe_model.geom(f"{_PAD_PREFIX[f]}_pad")
            self.pad_radius[k] = g.size[0]
            spec.body(f"{_PAD_PREFIX[f]}_dist").add_geom(
                name=f"{_PAD_PREFIX[f]}_probe", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[PROBE_RADIUS, 0, 0],
                pos=g.pos.tolist(), contype=0, conaffinity=0, group=5, rgba=[1, 0, 0, 0])
        frame = spec.worldbody.add_frame(pos=[0, 0, 0])
        spec.attach(asset.build(BuildRequest()), prefix=OBJ_PREFIX, frame=frame)
        if table:
            spec.worldbody.add_geom(name=TABLE_GEOM, type=mujoco.mjtGeom.mjGEOM_PLANE, size=[1, 1, 0.01],
                                    rgba=[0.6, 0.55, 0.5, 1])
        spec.option.gravity = [0, 0, 0]
        self.model = m = spec.compile()
        self.data = mujoco.MjData(m)
        self._probe_data = mujoco.MjData(m)
        self._resolve(m)
        mujoco.mj_forward(m, self.data)
        self._object_frame()

    # ------------------------------------------------------------------------------------ index metadata
    def _resolve(self, m: mujoco.MjModel) -> None:
        jid = m.joint(FREE_JOINT).id
        self.free_qadr = int(m.jnt_qposadr[jid])
        self.free_dadr = int(m.jnt_dofadr[jid])
        self.joint_qadr = np.array([m.jnt_qposadr[m.joint(j).id] for j in HAND_JOINTS])  # [16]
        self.joint_dadr = np.array([m.jnt_dofadr[m.joint(j).id] for j in HAND_JOINTS])  # [16]
        self.joint_range = np.array([m.jnt_range[m.joint(j).id] for j in HAND_JOINTS])  # [16, 2]
        self.dof_cols = np.concatenate([np.arange(self.free_dadr, self.free_dadr + 6), self.joint_dadr])  # [22]
        self._cols = slice(0, NX) if np.array_equal(self.dof_cols, np.arange(NX)) else self.dof_cols
        self.finger_joint_index = {f: np.array([HAND_JOINTS.index(j) for j in JOINTS_BY_FINGER[f]])
                                   for f in FINGER_ORDER}
        self.probe_geom = np.array([m.geom(f"{_PAD_PREFIX[f]}_probe").id for f in FINGER_ORDER])  # [4]
        self.pad_geom = np.array([m.geom(f"{_PAD_PREFIX[f]}_pad").id for f in FINGER_ORDER])  # [4]
        self.pad_body = m.geom_bodyid[self.pad_geom].copy()  # [4]
        hand_root = m.body(ROOT_BODY).id
        is_hand_body = np.array([self._is_descendant(m, b, hand_root) for b in range(m.nbody)])
        geom_hand = is_hand_body[m.geom_bodyid]
        collides = (m.geom_contype != 0) | (m.geom_conaffinity != 0)
        self.hand_geoms = np.flatnonzero(geom_hand & collides)  # [H]
        is_table = np.zeros(m.ngeom, dtype=bool)
        if self.table:
            is_table[m.geom(TABLE_GEOM).id] = True
        self.object_geoms = np.flatnonzero(~geom_hand & collides & ~is_table)  # [G] the contact surface
        if self.object_geoms.size == 0:
            raise AssetError(f"object '{self.object_id}' has no collision geoms")
        self.geom_is_hand = geom_hand
        # finger index per geom (-1: palm, mount, object): hand/hand contacts count between different fingers
        self.geom_finger = -np.ones(m.ngeom, dtype=int)
        for k, f in enumerate(FINGER_ORDER):
            pre = _PAD_PREFIX[f] + "_"
            for g in self.hand_geoms:
                if m.body(int(m.geom_bodyid[g])).name.startswith(pre):
                    self.geom_finger[g] = k
        self.hand_slot = -np.ones(m.ngeom, dtype=int)
        self.hand_slot[self.hand_geoms] = np.arange(self.hand_geoms.size)
        m.geom_margin[self.hand_geoms] = COLLISION_MARGIN
        # pad facing direction in the distal body frame: the palm's -z at the zero pose (fingers curl
        # towards it), measured as the direction the pad centre moves when the last joint flexes.
        self.pad_dir_local = np.zeros((4, 3))
        d = self._probe_data
        d.qpos[:] = m.qpos0
        d.qpos[self.free_qadr + 3] = 1.0
        for k, f in enumerate(FINGER_ORDER):
            last = self.joint_qadr[self.finger_joint_index[f][-1]]
            mujoco.mj_kinematics(m, d)
            c0 = d.geom_xpos[self.probe_geom[k]].copy()
            d.qpos[last] += 1e-3
            mujoco.mj_kinematics(m, d)
            c1 = d.geom_xpos[self.probe_geom[k]].copy()
            d.qpos[last] -= 1e-3
            v = (c1 - c0) / np.linalg.norm(c1 - c0)
            self.pad_dir_local[k] = d.xmat[self.pad_body[k]].reshape(3, 3).T @ v

    @staticmethod
    def _is_descendant(m, b: int, root: int) -> bool:
        while b > 0:
            if b == root:
                return True
            b = m.body_parentid[b]
        return False

    def _object_frame(self) -> None:
        m, d = self.model, self.data
        root = m.body(f"{OBJ_PREFIX}root").id
        self.object_com = d.subtree_com[root].copy()  # [3]
        lo = np.full(3, np.inf)
        hi = -lo
        for g in self.object_geoms:
            r = m.geom_rbound[g]
            lo = np.minimum(lo, d.geom_xpos[g] - r)
            hi = np.maximum(hi, d.geom_xpos[g] + r)
        self.object_lo, self.object_hi = lo, hi
        self.rho = float(0.5 * np.linalg.norm(np.asarray(self.info.size)))
        """Characteristic length (m) dividing torques: half the diagonal of the object's size box."""

    def site(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """World position [3] and z axis [3] of an object site (e.g. ``activation``, ``actuation_dir``)."""
        sid = self.model.site(f"{OBJ_PREFIX}{name}").id
        return self.data.site_xpos[sid].copy(), self.data.site_xmat[sid].reshape(3, 3)[:, 2].copy()

    # ------------------------------------------------------------------------------------ configuration
    def qpos(self, ref_pos: np.ndarray, ref_quat: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Full qpos [nq] for decision vector x [22] about the reference pose."""
        q = self.model.qpos0.copy()
        a = self.free_qadr
        q[a:a + 3] = ref_pos + x[IX_POS]
        quat = np.zeros(4)
        mujoco.mju_mulQuat(quat, np.asarray(ref_quat, float), so3_exp(x[IX_ROT]))
        mujoco.mju_normalize4(quat)
        q[a + 3:a + 7] = quat
        q[self.joint_qadr] = x[IX_JOINTS]
        return q

    def set_qpos(self, qpos: np.ndarray, *, jacobians: bool = True) -> None:
        d = self.data
        d.qpos[:] = qpos
        mujoco.mj_kinematics(self.model, d)
        if jacobians:
            mujoco.mj_comPos(self.model, d)

    def x_jacobian(self, point: np.ndarray, body: int, rot_jr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(d point/dx [3, 22], d angle/dx [3, 22]) of a point fixed to ``body`` at the current state."""
        jp = np.empty((3, self.model.nv))
        jr = np.empty((3, self.model.nv))
        mujoco.mj_jac(self.model, self.data, jp, jr, point, body)
        jp, jr = jp[:, self._cols], jr[:, self._cols]  # a view when the hand's dofs come first (they do)
        jp[:, IX_ROT] = jp[:, IX_ROT] @ rot_jr
        jr[:, IX_ROT] = jr[:, IX_ROT] @ rot_jr
        return jp, jr

    # ------------------------------------------------------------------------------------ geometry
    def _point_distance(self, geom: int, g2: int, fromto: np.ndarray) -> float:
        return mujoco.mj_geomDistance(self.model, self.data, geom, g2, 0.5, fromto)

    def nearest(self, probe: int) -> tuple[float, np.ndarray, int]:
        """Signed distance of a probe centre to the object, nearest surface point [3], nearest geom id."""
        best, best_pt, best_g = np.inf, None, -1
        ft = np.zeros(6)
        for g in self.object_geoms:
            dist = self._point_distance(probe, int(g), ft)
            if dist < best:
                best, best_pt, best_g = dist, ft[3:].copy(), int(g)
        return best + PROBE_RADIUS, best_pt, best_g

    def point_distance(self, point: np.ndarray) -> float:
        """Signed distance (m) of a world point to the object surface (negative inside)."""
        probe = int(self.probe_geom[0])
        gx = self.data.geom_xpos[probe]
        saved = gx.copy()
        gx[:] = point
        try:
            return self.nearest(probe)[0]
        finally:
            gx[:] = saved

    @staticmethod
    def _normal_at(centre: np.ndarray, point: np.ndarray, dist: float) -> np.ndarray:
        v = centre - point
        nv = np.sqrt(v @ v)
        if nv < 1e-9:
            return np.array([0.0, 0, 1])
        return v / nv if dist >= 0 else -v / nv

    def contacts(self, rot_jr: np.ndarray, *, hessian: bool = True) -> Contacts:
        """Pad state and derivatives at the current ``data`` state (after :meth:`set_qpos`).

        ``hessian=False`` treats the surface as locally flat (normal derivative 0): cheaper, for the settle."""
        d, m = self.data, self.model
        centre = d.geom_xpos[self.probe_geom].copy()  # [4, 3]
        out = Contacts(centre=centre, dist=np.zeros(4), point=np.zeros((4, 3)), normal=np.zeros((4, 3)),
                       pad_dir=np.zeros((4, 3)), jac_centre=np.zeros((4, 3, NX)), jac_point=np.zeros((4, 3, NX)),
                       jac_normal=np.zeros((4, 3, NX)), jac_pad_dir=np.zeros((4, 3, NX)))
        ft = np.zeros(6)
        for k in range(4):
            probe = int(self.probe_geom[k])
            sd, pt, g = self.nearest(probe)
            n = self._normal_at(centre[k], pt, sd - PROBE_RADIUS)
            # Hessian of the distance field: central differences of the normal on the nearest geom.
            H = np.zeros((3, 3))
            gx = d.geom_xpos[probe]
            for a in range(3 if hessian else 0):
                gx[a] += HESSIAN_STEP
                dd = mujoco.mj_geomDistance(m, d, probe, g, 0.5, ft)
                n_plus = self._normal_at(gx, ft[3:], dd)
                gx[a] -= 2 * HESSIAN_STEP
                dd = mujoco.mj_geomDistance(m, d, probe, g, 0.5, ft)
                H[:, a] = (n_plus - self._normal_at(gx, ft[3:], dd)) / (2 * HESSIAN_STEP)
                gx[a] += HESSIAN_STEP
            H = 0.5 * (H + H.T)
            jc, jr = self.x_jacobian(centre[k], int(self.pad_body[k]), rot_jr)
            u = d.xmat[self.pad_body[k]].reshape(3, 3) @ self.pad_dir_local[k]
            Hj = H @ jc
            out.dist[k] = sd - self.pad_radius[k]
            out.point[k] = pt
            out.normal[k] = n
            out.pad_dir[k] = u
            out.jac_centre[k] = jc
            out.jac_normal[k] = Hj
            # point = centre - sd * n  =>  d point = jc - n (n^T jc) - sd * H jc
            out.jac_point[k] = jc - np.outer(n, n @ jc) - sd * Hj
            out.jac_pad_dir[k] = -skew(u) @ jr
        return out

    def penetration(self, rot_jr: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray | None]:
        """Per hand geom the smallest signed distance (m) to the object or another finger, and its
        gradient w.r.t. x: ([H], [H, 22] or None). Geoms with nothing within the margin read the margin."""
        m, d = self.model, self.data
        mujoco.mj_collision(m, d)
        H = self.hand_geoms.size
        val = np.full(H, COLLISION_MARGIN)
        worst = -np.ones(H, dtype=int)
        is_hand, finger, slot = self.geom_is_hand, self.geom_finger, self.hand_slot
        for i in range(d.ncon):
            c = d.contact[i]
            g1, g2 = c.geom1, c.geom2
            h1, h2 = is_hand[g1], is_hand[g2]
            if h1 and h2 and (finger[g1] < 0 or finger[g2] < 0 or finger[g1] == finger[g2]):
                continue  # palm/finger and same-finger overlaps are part of the LEAP model's shapes
            dist = c.dist
            for g, is_h in ((g1, h1), (g2, h2)):
                if is_h and dist < val[slot[g]]:
                    val[slot[g]] = dist
                    worst[slot[g]] = i
        if rot_jr is None:
            return val, None
        grad = np.zeros((H, NX))
        for s in np.flatnonzero(worst >= 0):
            grad[s] = self._pair_gradient(d.contact[int(worst[s])], rot_jr)
        return val, grad

    def _pair_gradient(self, c, rot_jr) -> np.ndarray:
        """d(contact distance)/dx: moving geom2 along +normal increases it, moving geom1 decreases it."""
        m = self.model
        pos = c.pos.copy()
        n = c.frame[:3].copy()
        gd = np.zeros(NX)
        if self.geom_is_hand[c.geom2]:
            gd += n @ self.x_jacobian(pos, int(m.geom_bodyid[c.geom2]), rot_jr)[0]
        if self.geom_is_hand[c.geom1]:
            gd -= n @ self.x_jacobian(pos, int(m.geom_bodyid[c.geom1]), rot_jr)[0]
        return gd


@lru_cache(maxsize=16)
def hand_object(object_id: str, table: bool = False) -> HandObject:
    """The cached model for one object (one per process; not thread-safe: one ``MjData`` inside)."""
    return HandObject(object_id, table)


__all__ = ["FINGER_ORDER", "HandObject", "NX", "hand_object", "so3_exp", "so3_right_jacobian"]
