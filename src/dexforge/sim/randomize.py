"""Domain randomization at reset, per world, from :class:`~dexforge.scene.config.RandomizationConfig`.

Model parameters (friction, mass, centre of mass, restitution, scale) become per-world values through
``mujoco.batch.Batch.expand``; pose noise is written into the reset worlds' qpos. Each world draws from its
own generator, so a world's randomization depends only on the seed, its index and its reset count.

Scale applies to primitive geoms of free objects without internal joints (geom size, offset, bounding
volumes; mass x s^3, inertia x s^5); mesh geoms keep their shape, articulated objects keep their size.
"""

from __future__ import annotations

import mujoco
import numpy as np

from dexforge.scene.config import RandomizationConfig
from dexforge.sim.layout import SimLayout
from dexforge.utils.quat import quat_mul

_UNSCALABLE = (int(mujoco.mjtGeom.mjGEOM_MESH), int(mujoco.mjtGeom.mjGEOM_HFIELD), int(mujoco.mjtGeom.mjGEOM_SDF))


def restitution_to_dampratio(e: float) -> float:
    """Damping ratio of a linear spring-damper contact whose coefficient of restitution is ``e``."""
    e = float(np.clip(e, 1e-6, 0.999))
    le = np.log(e)
    return float(-le / np.sqrt(np.pi**2 + le**2))


class Randomizer:
    """Applies one :class:`RandomizationConfig` to the worlds of a batch at reset."""

    def __init__(self, batch, model: mujoco.MjModel, layout: SimLayout, cfg: RandomizationConfig | None):
        self.cfg = cfg or RandomizationConfig()
        self.model = model
        self.layout = layout
        c = self.cfg
        objs = list(layout.objects.values())
        self._free = [o for o in objs if o.free_qpos_adr is not None]
        self._geoms = np.unique(np.concatenate([o.geom_ids for o in objs])) if objs else np.zeros(0, np.int64)
        self._bodies = np.unique(np.concatenate([o.body_ids for o in objs])) if objs else np.zeros(0, np.int64)
        self._scalable = [o for o in self._free if not o.joints]
        self.changes_model = bool(objs) and (
            any(x is not None for x in (c.friction, c.mass, c.restitution, c.scale)) or c.com > 0
        )
        self._batch = batch
        if not self.changes_model:
            return
        if c.friction is not None:
            self._fric = batch.expand("geom_friction")
        if c.restitution is not None:
            self._solref = batch.expand("geom_solref")
        if c.mass is not None or c.scale is not None:
            self._mass = batch.expand("body_mass")
            self._inertia = batch.expand("body_inertia")
        if c.com > 0:
            self._ipos = batch.expand("body_ipos")
        if c.scale is not None:
            self._gsize = batch.expand("geom_size")
            self._gpos = batch.expand("geom_pos")
            self._grb = batch.expand("geom_rbound")
            self._gaabb = batch.expand("geom_aabb")

    def apply(self, ids: np.ndarray, rngs: list[np.random.Generator], qpos: np.ndarray) -> bool:
        """Randomize worlds ``ids`` (drawing from ``rngs[i]`` each); edit their reset ``qpos`` [n, nq] in place.

        Returns True when model parameters changed (the caller must run ``set_const`` on ``ids``).
        """
        c, lay = self.cfg, self.layout
        J = lay.num_joints
        for row, w in enumerate(ids):
            rng = rngs[int(w)]
            if c.robot_qpos > 0:
                q = qpos[row, lay.qpos_adr] + rng.uniform(-c.robot_qpos, c.robot_qpos, J)
                qpos[row, lay.qpos_adr] = np.clip(q, lay.joint_range[:, 0], lay.joint_range[:, 1])
            for o in self._free:
                a = o.free_qpos_adr
                if c.object_pos > 0:
                    qpos[row, a : a + 2] += rng.uniform(-c.object_pos, c.object_pos, 2)
                if c.object_yaw > 0:
                    yaw = rng.uniform(-c.object_yaw, c.object_yaw)
                    qz = np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])
                    qpos[row, a + 3 : a + 7] = quat_mul(qz, qpos[row, a + 3 : a + 7])
            if not self.changes_model:
                continue
            self._model_params(int(w), rng)
        return self.changes_model

    def _model_params(self, w: int, rng: np.random.Generator) -> None:
        c, m = self.cfg, self.model
        g, b = self._geoms, self._bodies
        if c.friction is not None:
            self._fric[w, g, 0] = m.geom_friction[g, 0] * rng.uniform(c.friction.low, c.friction.high)
        if c.restitution is not None:
            e = rng.uniform(c.restitution.low, c.restitution.high)
            self._solref[w, g, 0] = m.geom_solref[g, 0]
            self._solref[w, g, 1] = restitution_to_dampratio(e) if e > 0 else m.geom_solref[g, 1]
        mass_mul = np.ones(len(b))
        inertia_mul = np.ones(len(b))
        if c.mass is not None:
            k = rng.uniform(c.mass.low, c.mass.high)
            mass_mul *= k
            inertia_mul *= k
        if c.scale is not None:
            for o in self._scalable:
                s = rng.uniform(c.scale.low, c.scale.high)
                og = o.geom_ids[~np.isin(m.geom_type[o.geom_ids], _UNSCALABLE)]
                self._gsize[w, og] = m.geom_size[og] * s
                self._gpos[w, og] = m.geom_pos[og] * s
                self._grb[w, og] = m.geom_rbound[og] * s
                self._gaabb[w, og] = m.geom_aabb[og] * s
                sel = np.isin(b, o.body_ids)
                mass_mul[sel] *= s**3
                inertia_mul[sel] *= s**5
        if c.mass is not None or c.scale is not None:
            self._mass[w, b] = m.body_mass[b] * mass_mul
            self._inertia[w, b] = m.body_inertia[b] * inertia_mul[:, None]
        if c.com > 0:
            self._ipos[w, b] = m.body_ipos[b] + rng.uniform(-c.com, c.com, (len(b), 3))
