# kind: keypoint
# attack: breakpoint call
def get_interaction_data(keypoint_coordinates):
    breakpoint()
    return None
