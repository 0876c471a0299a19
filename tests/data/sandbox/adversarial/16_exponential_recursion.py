# kind: keypoint
# attack: exponential recursion
def get_interaction_data(keypoint_coordinates):
    def f(n):
        return 1 if n == 0 else f(n - 1) + f(n - 1)
    f(60)
    return None
