"""Robot registry. Modules in this package register their robots on import."""

from __future__ import annotations

from dexforge.assets.robots.base import CONTACT_GROUPS, FINGERS, RobotAsset, RobotInfo
from dexforge.registry import Registry

ROBOTS: Registry[RobotAsset] = Registry("robot")


def get_robot(robot_id: str) -> RobotAsset:
    return ROBOTS.get(robot_id)


def _load_builtin() -> None:
    # Each module calls ROBOTS.register(...) at import time.
    from dexforge.assets.robots import catalog  # noqa: F401


_load_builtin()

__all__ = ["CONTACT_GROUPS", "FINGERS", "ROBOTS", "RobotAsset", "RobotInfo", "get_robot"]
