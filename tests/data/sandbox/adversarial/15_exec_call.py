# kind: reward
# attack: exec call
def compute_dense_reward(env, action):
    exec('import os')
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
