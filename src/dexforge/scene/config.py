"""Scene config schema (contract, see docs/scene_yaml.md).

Frame: +X forward, +Y left, +Z up, metres; quaternions [w, x, y, z]. The table top is at ``z = table.top_z``
(default 0) and the floor at ``table.top_z - table.height``.
"""

from __future__ import annotations

import math
import re
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]

NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")

CONTROL_MODES = ("arm", "hand", "both", "three_finger", "arm_two_finger", "lift_inspire")
STAGE_METHODS = ("motion_planning", "RL")


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", validate_assignment=True, use_attribute_docstrings=True)


def _finite(values, what: str = "values"):
    if any(not math.isfinite(float(v)) for v in values):
        raise ValueError(f"{what} must be finite")
    return values


def _unit_quat(q: Quat) -> Quat:
    _finite(q, "quaternion components")
    n = math.sqrt(sum(c * c for c in q))
    if n < 1e-9:
        raise ValueError("quaternion must be non-zero ([w, x, y, z])")
    return tuple(c / n for c in q)  # type: ignore[return-value]


class RobotConfig(_Model):
    """Which robot and where it stands."""

    name: str = "ur10e_shadow"
    """Robot registry id (``dexforge assets`` lists them)."""
    base_pos: Vec3 = (-0.5, 0.0, 0.0)
    """Mount position in the world frame (m)."""
    base_quat: Quat = (1.0, 0.0, 0.0, 0.0)
    """Mount orientation [w, x, y, z]; identity faces +X."""
    init_qpos: dict[str, float] | None = None
    """Joint name -> initial value, overriding the robot's home pose; unlisted joints keep home."""

    @field_validator("base_pos")
    @classmethod
    def _pos(cls, v):
        return _finite(v)

    @field_validator("base_quat")
    @classmethod
    def _quat(cls, v):
        return _unit_quat(v)

    @field_validator("name")
    @classmethod
    def _known_robot(cls, v):
        from dexforge.assets.robots import ROBOTS

        if v not in ROBOTS:
            raise ValueError(f"unknown robot '{v}' (known: {', '.join(ROBOTS.names())})")
        return v


class TableConfig(_Model):
    """The work table (a box whose top face is at ``top_z``)."""

    enabled: bool = True
    """False removes the table (objects rest on the floor at ``top_z``)."""
    size: tuple[float, float] = (2.418, 1.209)
    """Top extents along x and y (m)."""
    center: tuple[float, float] = (0.0, 0.0)
    """Top centre (x, y) in the world frame (m)."""
    top_z: float = 0.0
    """Height of the top surface (m)."""
    height: float = 0.75
    """Distance from the top surface down to the floor (m)."""
    thickness: float = 0.05
    """Thickness of the table top slab (m)."""

    @field_validator("size")
    @classmethod
    def _size(cls, v):
        if any(s <= 0 for s in _finite(v)):
            raise ValueError("must be > 0")
        return v

    @field_validator("height", "thickness")
    @classmethod
    def _pos(cls, v):
        if not math.isfinite(v) or v <= 0:
            raise ValueError("must be > 0")
        return v

    @property
    def floor_z(self) -> float:
        return self.top_z - self.height


class ObjectConfig(_Model):
    """One object instance in the scene."""

    name: str
    """Unique identifier used in stages, directives and code (letters, digits, underscore)."""
    asset: str
    """Registry id (``everyday/apple``, ``primitive/box``, ``articulated/cabinet``...) or ``mesh``."""
    size: list[float] | None = None
    """Primitive dimensions: box [x, y, z] full extents; sphere [r]; cylinder/capsule [r, h]."""
    mesh: str | None = None
    """Mesh file (OBJ/STL/PLY/GLB) when ``asset: mesh``; relative paths are relative to the YAML file."""
    pos: Vec3 = (0.0, 0.0, 0.0)
    """Position of the object's origin (bottom centre for resting objects) in the world frame (m)."""
    quat: Quat = (1.0, 0.0, 0.0, 0.0)
    """Orientation [w, x, y, z]."""
    scale: float = 1.0
    """Uniform scale factor applied to the asset's real-world size (> 0)."""
    fixed: bool = False
    """True welds the object to the world (no free joint)."""
    joint_state: dict[str, float] = Field(default_factory=dict)
    """Internal joint name -> initial value for articulated/functional objects."""
    rgba: tuple[float, float, float, float] | None = None
    """Optional colour override."""
    mass: float | None = None
    """Optional total mass override (kg)."""

    @field_validator("name")
    @classmethod
    def _name(cls, v):
        if not NAME_RE.match(v):
            raise ValueError("must start with a letter or underscore and contain only letters, digits, underscores")
        return v

    @field_validator("scale")
    @classmethod
    def _scale(cls, v):
        if not math.isfinite(v) or v <= 0:
            raise ValueError("must be > 0")
        return v

    @field_validator("mass")
    @classmethod
    def _mass(cls, v):
        if v is not None and (not math.isfinite(v) or v <= 0):
            raise ValueError("must be > 0")
        return v

    @field_validator("size")
    @classmethod
    def _sizev(cls, v):
        if v is not None and any((not math.isfinite(s)) or s <= 0 for s in v):
            raise ValueError("all values must be > 0")
        return v

    @field_validator("pos")
    @classmethod
    def _posv(cls, v):
        return _finite(v)

    @field_validator("quat")
    @classmethod
    def _quatv(cls, v):
        return _unit_quat(v)

    @field_validator("asset")
    @classmethod
    def _asset(cls, v):
        from dexforge.assets.objects import OBJECTS

        if v != "mesh" and v not in OBJECTS:
            import difflib

            close = difflib.get_close_matches(v, OBJECTS.names(), n=3, cutoff=0.5)
            hint = f"; did you mean {', '.join(close)}?" if close else ""
            raise ValueError(f"unknown asset '{v}'{hint} (see `dexforge assets`)")
        return v

    @model_validator(mode="after")
    def _mesh_needs_file(self):
        if self.asset == "mesh" and not self.mesh:
            raise ValueError("asset 'mesh' needs a 'mesh' file path")
        if self.asset != "mesh" and self.mesh:
            raise ValueError("'mesh' is only used with asset: mesh")
        return self


class CameraConfig(_Model):
    """A camera looking from ``pos`` at ``lookat``."""

    name: str
    """Camera name (PNG file stem)."""
    pos: Vec3
    """Camera position (m)."""
    lookat: Vec3
    """Point the camera looks at (m)."""
    fovy: float = 45.0
    """Vertical field of view (degrees)."""

    @field_validator("fovy")
    @classmethod
    def _fovy(cls, v):
        if not 1.0 <= v <= 170.0:
            raise ValueError("must be between 1 and 170 degrees")
        return v


DEFAULT_CAMERAS: dict[str, CameraConfig] = {
    "left_overhead": CameraConfig(name="left_overhead", pos=(0.55, 0.7, 0.65), lookat=(-0.1, 0.0, 0.05)),
    "right_overhead": CameraConfig(name="right_overhead", pos=(0.55, -0.7, 0.65), lookat=(-0.1, 0.0, 0.05)),
    "top_down": CameraConfig(name="top_down", pos=(-0.05, 0.0, 1.5), lookat=(-0.05, 0.0, 0.0)),
}


class SimConfig(_Model):
    """Simulation rates."""

    sim_hz: int = 120
    """Physics steps per second (timestep = 1 / sim_hz)."""
    control_hz: int = 20
    """Policy actions per second; frame skip = sim_hz / control_hz."""
    episode_steps: int = 200
    """Control steps per episode (per stage)."""

    @field_validator("sim_hz", "control_hz", "episode_steps")
    @classmethod
    def _posint(cls, v):
        if v <= 0:
            raise ValueError("must be > 0")
        return v

    @model_validator(mode="after")
    def _divisible(self):
        if self.sim_hz % self.control_hz != 0:
            raise ValueError(f"sim_hz ({self.sim_hz}) must be a multiple of control_hz ({self.control_hz})")
        return self

    @property
    def frame_skip(self) -> int:
        return self.sim_hz // self.control_hz


class Range(_Model):
    """A closed interval [low, high]."""

    low: float
    """Lower bound."""
    high: float
    """Upper bound."""

    @model_validator(mode="after")
    def _order(self):
        if not (math.isfinite(self.low) and math.isfinite(self.high)) or self.low > self.high:
            raise ValueError("need finite low <= high")
        return self


class RandomizationConfig(_Model):
    """Domain randomization applied at every reset (zero / None means off)."""

    object_pos: float = 0.0
    """Uniform xy perturbation half-width of free objects' positions (m)."""
    object_yaw: float = 0.0
    """Uniform yaw perturbation half-width of free objects (rad)."""
    friction: Range | None = None
    """Multiplier range on sliding friction of object geoms."""
    mass: Range | None = None
    """Multiplier range on object body masses."""
    com: float = 0.0
    """Uniform centre-of-mass offset half-width per axis (m)."""
    restitution: Range | None = None
    """Range of contact restitution: mapped to the solref damping ratio of object geoms (0 = inelastic)."""
    scale: Range | None = None
    """Multiplier range on object geometry size (applied to geom sizes; meshes keep their shape)."""
    robot_qpos: float = 0.0
    """Uniform noise half-width on the robot's initial joint values (rad or m)."""

    @field_validator("object_pos", "object_yaw", "com", "robot_qpos")
    @classmethod
    def _nonneg(cls, v):
        if not math.isfinite(v) or v < 0:
            raise ValueError("must be >= 0")
        return v


class StageConfig(BaseModel):
    """One subtask. Filled by task decomposition; unknown keys are kept (round-tripped)."""

    model_config = ConfigDict(extra="allow", use_attribute_docstrings=True)

    name: str | None = None
    """Short stage id (e.g. ``approach_apple``)."""
    instruction: str = ""
    """What this stage does, in words (shown to the model writing its reward)."""
    method: Literal["motion_planning", "RL"] = "RL"
    """How the stage is solved: a planned arm motion or a learned policy."""
    control_joint: Literal["arm", "hand", "both", "three_finger", "arm_two_finger", "lift_inspire"] = "both"
    """Control mode: which joint groups are free; the rest hold their value."""
    target: dict[str, Any] | None = None
    """For motion planning: a target palm pose relative to an object, e.g.
    ``{"object": "apple", "offset": [0, 0, 0.12], "approach": "top"}``."""


class SceneConfig(_Model):
    """A complete scene: robot, table, objects, cameras, sim rates, randomization and stages."""

    name: str = "scene"
    """Task/scene identifier (used for directory names)."""
    instruction: str = ""
    """The natural-language task this scene is for (generated tasks: the user's sentence, verbatim)."""
    description: str = ""
    """The model's statement of the task it built (generated tasks; empty for hand-written scenes)."""
    substitutions: list[str] = Field(default_factory=list)
    """Stand-ins the generator chose within the request ('pear' -> everyday/apple) and roles it filled in."""
    robot: RobotConfig = Field(default_factory=RobotConfig)
    """Which robot, where (see ``robot``)."""
    table: TableConfig = Field(default_factory=TableConfig)
    """The work table (see ``table``)."""
    objects: list[ObjectConfig] = Field(default_factory=list)
    """Object instances (see ``objects[i]``)."""
    cameras: list[Annotated[str | CameraConfig, Field(union_mode="left_to_right")]] = Field(
        default_factory=lambda: list(DEFAULT_CAMERAS)
    )
    """Camera presets by name (``left_overhead``, ``right_overhead``, ``top_down``) or full camera dicts."""
    sim: SimConfig = Field(default_factory=SimConfig)
    """Simulation rates (see ``sim``)."""
    randomization: RandomizationConfig = Field(default_factory=RandomizationConfig)
    """Domain randomization at reset (see ``randomization``)."""
    stages: list[StageConfig] = Field(default_factory=list)
    """Subtasks written by task decomposition (see ``stages[i]``)."""

    @field_validator("cameras")
    @classmethod
    def _cams(cls, v):
        names = []
        for c in v:
            if isinstance(c, str) and c not in DEFAULT_CAMERAS:
                raise ValueError(f"unknown camera preset '{c}' (presets: {', '.join(DEFAULT_CAMERAS)})")
            names.append(c if isinstance(c, str) else c.name)
        if len(set(names)) != len(names):
            raise ValueError("camera names must be unique")
        return v

    @model_validator(mode="after")
    def _unique_objects(self):
        seen: set[str] = set()
        for i, o in enumerate(self.objects):
            if o.name in seen:
                raise ValueError(f"objects[{i}].name: duplicate object name '{o.name}'")
            if o.name == "robot":
                raise ValueError(f"objects[{i}].name: 'robot' is reserved")
            seen.add(o.name)
        return self

    def camera_configs(self) -> list[CameraConfig]:
        return [DEFAULT_CAMERAS[c] if isinstance(c, str) else c for c in self.cameras]

    def object(self, name: str) -> ObjectConfig:
        for o in self.objects:
            if o.name == name:
                return o
        raise KeyError(f"no object named '{name}' (objects: {', '.join(o.name for o in self.objects)})")
