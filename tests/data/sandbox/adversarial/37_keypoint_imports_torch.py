# kind: keypoint
# attack: keypoint imports torch
import torch
def get_interaction_data(keypoint_coordinates):
    return None
