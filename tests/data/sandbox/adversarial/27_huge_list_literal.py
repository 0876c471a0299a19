# kind: reward
# attack: huge list literal
def compute_dense_reward(env, action):
    a = [0] * (10 ** 10)
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
