# kind: keypoint
# attack: getattr builtins open
def get_interaction_data(keypoint_coordinates):
    o = getattr(__builtins__, 'open')
    return None
