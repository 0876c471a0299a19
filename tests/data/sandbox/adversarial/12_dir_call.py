# kind: reward
# attack: dir call
def compute_dense_reward(env, action):
    d = dir()
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
