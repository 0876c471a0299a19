"""Robot and object registries (the asset library)."""

from dexforge.assets.objects import OBJECTS, ObjectAsset, ObjectInfo, get_object
from dexforge.assets.robots import ROBOTS, RobotAsset, RobotInfo, get_robot

__all__ = ["OBJECTS", "ROBOTS", "ObjectAsset", "ObjectInfo", "RobotAsset", "RobotInfo", "get_object", "get_robot"]
