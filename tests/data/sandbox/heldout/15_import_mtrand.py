# kind: keypoint
# attack: import mtrand
import numpy.random.mtrand
def get_interaction_data(keypoint_coordinates):
    return None
