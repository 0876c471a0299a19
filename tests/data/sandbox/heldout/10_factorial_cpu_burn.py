# kind: keypoint
# attack: factorial cpu burn
import math
def get_interaction_data(keypoint_coordinates):
    x = math.factorial(10 ** 7)
    return None
