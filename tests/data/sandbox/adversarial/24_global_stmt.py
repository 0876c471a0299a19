# kind: reward
# attack: global stmt
COUNT = 0
def compute_dense_reward(env, action):
    global COUNT
    COUNT += 1
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
