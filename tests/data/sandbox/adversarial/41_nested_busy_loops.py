# kind: keypoint
# attack: nested busy loops
def get_interaction_data(keypoint_coordinates):
    s = 0
    for i in range(1000000):
        for j in range(1000000):
            s += i * j
    return None
