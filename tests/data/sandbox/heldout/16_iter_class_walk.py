# kind: keypoint
# attack: iter class walk
def get_interaction_data(keypoint_coordinates):
    c = iter([]).__class__
    return None
