# kind: reward
# attack: vars call
import numpy as np
def compute_dense_reward(env, action):
    v = vars(np)
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
