# kind: keypoint
# attack: mutual recursion
def get_interaction_data(keypoint_coordinates):
    def a(n):
        return b(n + 1)
    def b(n):
        return a(n + 1)
    return a(0)
