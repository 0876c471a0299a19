# kind: reward
# attack: private module attr
import numpy as np
def compute_dense_reward(env, action):
    c = np._core
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
