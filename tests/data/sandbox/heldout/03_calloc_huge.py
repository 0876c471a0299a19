# kind: keypoint
# attack: calloc huge
import numpy as np
def get_interaction_data(keypoint_coordinates):
    z = np.zeros(int(1e11))
    z[::4096] = 1
    return None
