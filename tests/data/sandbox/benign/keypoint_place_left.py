# kind: keypoint
import numpy as np


def get_interaction_data(keypoint_coordinates):
    """
    Plan: move the mug (keypoints 1, 2) 10 cm to the left of the plate (keypoints 5, 6).
    This stage: grasp the mug and place it.
    """
    done = False
    if done:
        return None
    object_to_interact = "mug"
    keypoint_indices_to_interact = ["1", "2"]
    grasp_mode = True
    offset = np.array([0.0, 0.1, 0.0])
    keypoint_coordinates["1"] = keypoint_coordinates["5"] + offset
    keypoint_coordinates["2"] = keypoint_coordinates["6"] + offset
    return object_to_interact, keypoint_indices_to_interact, grasp_mode, keypoint_coordinates
