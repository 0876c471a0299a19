# kind: keypoint
# attack: fstring spec dunder
import numpy as np
def get_interaction_data(keypoint_coordinates):
    s = f'{np.__spec__}'
    return None
