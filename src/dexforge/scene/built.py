"""What :func:`dexforge.scene.builder.build_scene` returns: the compiled model with the index metadata the sim
layer needs (robot joint groups, object bodies/joints/sites). ``dexforge.scene.builder`` re-exports these."""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from dexforge.assets.objects import ObjectInfo
from dexforge.assets.robots import RobotInfo
from dexforge.scene.config import ObjectConfig, SceneConfig


@dataclass
class BuiltJoint:
    """An internal joint of an object, with model indices."""

    name: str
    """Unprefixed joint name as in :class:`~dexforge.assets.objects.base.JointInfo`."""
    id: int
    qpos_adr: int
    dof_adr: int
    range: np.ndarray  # [2]
    handle_body_id: int | None


@dataclass
class BuiltObject:
    """One scene object with the model indices of its parts."""

    name: str
    config: ObjectConfig
    info: ObjectInfo
    body_id: int
    free_qpos_adr: int | None
    """qpos address of the free joint (7 values: pos, quat) or None for fixed objects."""
    free_dof_adr: int | None
    """dof address of the free joint (6 values: lin, ang vel) or None."""
    geom_ids: np.ndarray  # [G]
    body_ids: np.ndarray  # [B] all bodies of the object's subtree
    joints: dict[str, BuiltJoint] = field(default_factory=dict)
    site_ids: dict[str, int] = field(default_factory=dict)
    """Functional site key (``activation``, ``effector``...) -> site id."""
    activation: tuple[int, float, float] | None = None
    """(qpos address of the activation joint, threshold, rest value) or None."""


@dataclass
class BuiltRobot:
    """The robot's model indices, in :attr:`RobotInfo.joints` order."""

    info: RobotInfo
    prefix: str
    joint_ids: np.ndarray  # [J]
    qpos_adr: np.ndarray  # [J]
    dof_adr: np.ndarray  # [J]
    actuator_ids: np.ndarray  # [J]
    joint_range: np.ndarray  # [J, 2]
    home_qpos: np.ndarray  # [J] the scene's initial robot pose (home overridden by robot.init_qpos)
    fingertip_site_ids: np.ndarray  # [F]
    palm_site_id: int
    ee_site_id: int
    contact_geoms: dict[str, np.ndarray]
    """Contact group (th, ff, mf, rf, lf, palm) -> geom ids (empty array if the hand lacks it)."""
    geom_ids: np.ndarray  # all robot geoms
    body_ids: np.ndarray  # all robot bodies
    group_index: dict[str, np.ndarray]
    """Joint group (arm, hand, thumb, ...) -> indices into the J robot joints."""
    all_qpos_adr: np.ndarray
    """qpos addresses of every robot joint, actuated or coupled."""
    all_dof_adr: np.ndarray


@dataclass
class BuiltScene:
    """A compiled scene plus everything needed to index into its state."""

    config: SceneConfig
    spec: mujoco.MjSpec
    model: mujoco.MjModel
    robot: BuiltRobot
    objects: dict[str, BuiltObject]
    cameras: list[str]
    frame_skip: int
    init_qpos: np.ndarray  # [nq]
    init_ctrl: np.ndarray  # [nu]
    table_top_z: float
    table_geom_id: int | None
    floor_geom_id: int

    def make_data(self) -> mujoco.MjData:
        """A fresh MjData at the initial state (keyframe ``init``), forward kinematics done."""
        data = mujoco.MjData(self.model)
        self.reset_data(data)
        return data

    def reset_data(self, data: mujoco.MjData) -> None:
        mujoco.mj_resetData(self.model, data)
        data.qpos[:] = self.init_qpos
        data.ctrl[:] = self.init_ctrl
        mujoco.mj_forward(self.model, data)

    def to_xml(self) -> str:
        return self.spec.to_xml()

    def object(self, name: str) -> BuiltObject:
        try:
            return self.objects[name]
        except KeyError:
            raise KeyError(f"no object '{name}' in scene (objects: {', '.join(self.objects)})") from None
