# kind: reward
# attack: reduce ex
def compute_dense_reward(env, action):
    r = action.__reduce_ex__(2)
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
