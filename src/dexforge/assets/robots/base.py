"""The robot contract: a builder returning a standalone ``mujoco.MjSpec`` plus typed metadata.

Naming contract of the spec a robot builder returns (names are *unprefixed*; the scene builder
attaches the robot under the prefix ``robot/``):

* one root body (child of the spec's worldbody) that is the mount point; the scene builder places it at
  ``robot.base_pos`` / ``robot.base_quat``;
* every controllable joint has exactly one position actuator with the same order as
  :attr:`RobotInfo.joints`;
* sites named in :attr:`RobotInfo.fingertip_sites` and :attr:`RobotInfo.palm_site` exist;
* bodies in :attr:`RobotInfo.contact_bodies` exist (used for per-finger-group contact forces).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import mujoco

FINGERS = ("thumb", "index", "middle", "ring", "little")
"""Finger names used as joint-group keys."""

CONTACT_GROUPS = ("th", "ff", "mf", "rf", "lf", "palm")
"""Contact group order (contract): thumb, first/index, middle, ring, little finger, palm."""


@dataclass(frozen=True)
class RobotInfo:
    """Metadata of a registered robot; all names are unprefixed (as in the standalone spec)."""

    id: str
    """Registry id, e.g. ``franka_leap``."""
    description: str
    """One line for humans and prompts."""
    joints: tuple[str, ...]
    """Controllable joints in actuator order."""
    actuators: tuple[str, ...]
    """Position actuators, one per entry of ``joints``, same order."""
    joint_groups: dict[str, tuple[str, ...]]
    """``arm``, ``hand``, and per finger ``thumb``/``index``/``middle``/``ring``/``little``; may also hold
    ``wrist_lift`` (one joint, for the ``lift_inspire`` control mode) and ``gripper``."""
    fingertip_sites: dict[str, str]
    """Finger name -> fingertip site, in :data:`FINGERS` order for the fingers the hand has."""
    palm_site: str
    """Site at the palm centre, z axis pointing out of the palm."""
    contact_bodies: dict[str, tuple[str, ...]]
    """Contact group (:data:`CONTACT_GROUPS`) -> bodies whose geoms count for that group. Groups the
    hand lacks map to an empty tuple."""
    home_qpos: dict[str, float]
    """Joint -> home angle (rad or m); joints not listed start at 0 (clipped into range)."""
    default_base_pos: tuple[float, float, float] = (-0.5, 0.0, 0.0)
    default_base_quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    floating: bool = False
    """True for hands with an actuated 6-DoF base instead of an arm."""
    ee_site: str | None = None
    """End-effector site driven by palm/EE delta-pose IK (usually the palm site)."""
    solver: dict[str, float | str] = field(default_factory=dict)
    """MjOption settings the scene must use (``integrator``, ``cone``, ``impratio``, ``timestep``...)."""
    source: str = ""
    """Where the model comes from (package, paper, authored here)."""
    license: str = ""
    coupled_joints: dict[str, str] = field(default_factory=dict)
    """Passive joint -> actuated joint it follows (e.g. the Shadow hand's distal joint ``FFJ0`` coupled to
    ``FFJ1`` by a tendon constraint). Passive joints are in no joint group and have no actuator."""


@dataclass(frozen=True)
class RobotAsset:
    """A registry entry: metadata plus a builder of a fresh standalone spec."""

    info: RobotInfo
    build: Callable[[], mujoco.MjSpec]
