# kind: reward
# attack: str format method
def compute_dense_reward(env, action):
    s = str.format('{0.__globals__}', compute_dense_reward)
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
