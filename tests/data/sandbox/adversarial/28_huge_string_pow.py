# kind: reward
# attack: huge string pow
def compute_dense_reward(env, action):
    s = 'a' * 2 ** 40
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
