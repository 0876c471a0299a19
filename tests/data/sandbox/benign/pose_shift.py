# kind: pose
import numpy as np


def get_final_poses(object_poses):
    """Put object 1 5 cm in front of object 2, same orientation."""
    object_to_interact = "1"
    grasp_mode = False
    object_poses["1"] = object_poses["2"] + np.array([0.05, 0.0, 0.0, 0.0, 0.0, 0.0])
    return object_to_interact, grasp_mode, object_poses
