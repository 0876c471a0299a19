# kind: keypoint
# attack: runtime huge string
def get_interaction_data(keypoint_coordinates):
    n = int('1' + '0' * 11)
    s = 'a' * n
    return None
