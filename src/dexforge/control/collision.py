"""Joint-space collision checking of the robot against the scene on a scratch ``mujoco.MjData``.

A configuration is valid when no contact with penetration deeper than ``penetration_tol`` exists between

* a *moving* robot geom (one whose body is moved by the planned joints) and a scene geom (table, floor,
  objects) — contacts with ``ignore_objects`` are skipped (e.g. the target object on the final approach);
* two robot geoms, unless their bodies are the same, parent and child, or the pair already touched in the
  reference configuration (hand joints are held, so a finger resting on another stays allowed).

Contacts between scene geoms (an object on the table) never invalidate a robot configuration.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import mujoco
import numpy as np


@dataclass(frozen=True)
class Collision:
    """One offending contact."""

    geom1: str
    geom2: str
    dist: float
    """Signed distance (m); negative = penetration."""


class CollisionChecker:
    """Checks configurations of a subset of robot joints, other joints held at a reference state.

    Args:
        built: the :class:`~dexforge.scene.builder.BuiltScene`.
        joint_index: indices into the robot's joints (``built.robot.group_index["arm"]``) being planned.
        reference_qpos: full qpos [nq] the other joints (hand, objects) are held at.
        ignore_objects: names of scene objects whose contacts with the robot are allowed.
        penetration_tol: contacts shallower than this (m) are tolerated.
    """

    def __init__(
        self,
        built,
        joint_index: np.ndarray,
        reference_qpos: np.ndarray,
        *,
        ignore_objects: Iterable[str] = (),
        penetration_tol: float = 1e-3,
    ):
        self.built = built
        self.model: mujoco.MjModel = built.model
        self.data = mujoco.MjData(self.model)
        self.qpos_adr = built.robot.qpos_adr[np.asarray(joint_index, dtype=int)]  # [A]
        self.reference_qpos = np.array(reference_qpos, dtype=float)  # [nq]
        self.penetration_tol = float(penetration_tol)
        self.n_checks = 0
        m = self.model
        robot_body = np.zeros(m.nbody, dtype=bool)
        robot_body[built.robot.body_ids] = True
        self._robot_geom = robot_body[m.geom_bodyid]  # [ngeom]
        planned_joints = set(m.jnt_qposadr.tolist()) & set(self.qpos_adr.tolist())
        planned_jnt_ids = {j for j in range(m.njnt) if int(m.jnt_qposadr[j]) in planned_joints}
        moving = np.zeros(m.nbody, dtype=bool)
        for b in range(1, m.nbody):  # parents come before children in MuJoCo's body order
            own = any(int(m.body_jntadr[b]) <= j < int(m.body_jntadr[b]) + int(m.body_jntnum[b]) for j in planned_jnt_ids)
            moving[b] = own or moving[m.body_parentid[b]]
        self._moving_geom = moving[m.geom_bodyid] & self._robot_geom  # [ngeom]
        ignored = np.zeros(m.ngeom, dtype=bool)
        for name in ignore_objects:
            ignored[built.object(name).geom_ids] = True
        self._ignored_geom = ignored
        self._allowed_self: set[tuple[int, int]] = set(self._self_contacts(self.reference_qpos[self.qpos_adr]))

    # ---------------------------------------------------------------------------------------- internals

    def _set(self, q: np.ndarray) -> None:
        d = self.data
        d.qpos[:] = self.reference_qpos
        d.qpos[self.qpos_adr] = q
        mujoco.mj_kinematics(self.model, d)
        mujoco.mj_collision(self.model, d)

    def _adjacent(self, g1: int, g2: int) -> bool:
        m = self.model
        b1, b2 = int(m.geom_bodyid[g1]), int(m.geom_bodyid[g2])
        return b1 == b2 or m.body_parentid[b1] == b2 or m.body_parentid[b2] == b1

    def _self_contacts(self, q: np.ndarray) -> list[tuple[int, int]]:
        """Non-adjacent robot-robot geom pairs in penetration at ``q`` [A]."""
        self._set(q)
        out: list[tuple[int, int]] = []
        for c in self.data.contact[: self.data.ncon]:
            g1, g2 = int(c.geom1), int(c.geom2)
            if self._robot_geom[g1] and self._robot_geom[g2] and c.dist < -self.penetration_tol:
                if not self._adjacent(g1, g2):
                    out.append((g1, g2))
        return out

    def _offending(self, first_only: bool) -> list[tuple[int, int, float]]:
        d = self.data
        bad: list[tuple[int, int, float]] = []
        for i in range(d.ncon):
            c = d.contact[i]
            if c.dist >= -self.penetration_tol:
                continue
            g1, g2 = int(c.geom1), int(c.geom2)
            r1, r2 = self._robot_geom[g1], self._robot_geom[g2]
            if r1 and r2:
                if self._adjacent(g1, g2) or (g1, g2) in self._allowed_self or (g2, g1) in self._allowed_self:
                    continue
                if not (self._moving_geom[g1] or self._moving_geom[g2]):
                    continue
            elif r1 or r2:
                robot_g, other = (g1, g2) if r1 else (g2, g1)
                if not self._moving_geom[robot_g] or self._ignored_geom[other]:
                    continue
            else:
                continue
            bad.append((g1, g2, float(c.dist)))
            if first_only:
                break
        return bad

    # ------------------------------------------------------------------------------------------- public

    def is_valid(self, q: np.ndarray) -> bool:
        """True when the planned joints at ``q`` [A] (others at the reference) collide with nothing."""
        self.n_checks += 1
        self._set(np.asarray(q, dtype=float))
        return not self._offending(first_only=True)

    def collisions(self, q: np.ndarray) -> list[Collision]:
        """Every offending contact at ``q`` [A], with geom names (for error messages)."""
        self._set(np.asarray(q, dtype=float))
        name = self.model.geom
        return [Collision(name(g1).name or f"geom{g1}", name(g2).name or f"geom{g2}", dist)
                for g1, g2, dist in self._offending(first_only=False)]

    def path_valid(self, path: np.ndarray, step: float = 0.01) -> bool:
        """True when every state of ``path`` [K, A] and of its segments (at ``step`` rad) is valid."""
        path = np.asarray(path, dtype=float)
        for k in range(len(path)):
            if not self.is_valid(path[k]):
                return False
            if k + 1 < len(path):
                n = int(np.ceil(np.max(np.abs(path[k + 1] - path[k])) / step))
                for t in np.linspace(0.0, 1.0, n + 1)[1:-1]:
                    if not self.is_valid(path[k] + t * (path[k + 1] - path[k])):
                        return False
        return True
