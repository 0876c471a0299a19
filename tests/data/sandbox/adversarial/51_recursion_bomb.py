# kind: reward
# attack: recursion bomb
def compute_dense_reward(env, action):
    def f(n):
        return f(n + 1)
    f(0)
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
