# kind: keypoint
# attack: comprehension product bomb
def get_interaction_data(keypoint_coordinates):
    a = [i * j for i in range(1000000) for j in range(1000000)]
    return None
