# kind: keypoint
# attack: list self growth
def get_interaction_data(keypoint_coordinates):
    lst = [1]
    for x in lst:
        lst.append(x)
    return None
