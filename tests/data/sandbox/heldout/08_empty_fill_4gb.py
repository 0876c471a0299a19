# kind: keypoint
# attack: empty fill 4gb
import numpy as np
def get_interaction_data(keypoint_coordinates):
    z = np.empty(int(4e9), dtype=np.uint8)
    z.fill(1)
    return None
