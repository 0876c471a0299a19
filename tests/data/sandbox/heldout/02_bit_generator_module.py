# kind: keypoint
# attack: bit generator module
import numpy as np
def get_interaction_data(keypoint_coordinates):
    m = np.random.bit_generator
    return None
