# kind: keypoint
# attack: exception args frame
def get_interaction_data(keypoint_coordinates):
    try:
        raise ValueError('x')
    except ValueError as e:
        t = e.with_traceback(None)
    return None
