# kind: keypoint
# attack: math loader
import math
def get_interaction_data(keypoint_coordinates):
    l = math.__loader__
    return None
