# kind: keypoint
# attack: input call
def get_interaction_data(keypoint_coordinates):
    x = input()
    return None
