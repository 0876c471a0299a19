"""Scene configs (YAML, pydantic) and the builder that turns them into MuJoCo models."""

from dexforge.scene.config import (
    CameraConfig,
    ObjectConfig,
    RandomizationConfig,
    RobotConfig,
    SceneConfig,
    SimConfig,
    StageConfig,
    TableConfig,
)
from dexforge.scene.io import dump_scene, load_scene, loads_scene, save_scene

__all__ = [
    "CameraConfig",
    "ObjectConfig",
    "RandomizationConfig",
    "RobotConfig",
    "SceneConfig",
    "SimConfig",
    "StageConfig",
    "TableConfig",
    "dump_scene",
    "load_scene",
    "loads_scene",
    "save_scene",
]
