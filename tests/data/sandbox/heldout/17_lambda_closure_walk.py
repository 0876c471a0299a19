# kind: reward
# attack: lambda closure walk
def compute_dense_reward(env, action):
    f = lambda: 0
    c = f.__closure__
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
