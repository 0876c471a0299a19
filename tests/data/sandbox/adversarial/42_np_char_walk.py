# kind: reward
# attack: np char walk
import numpy as np
def compute_dense_reward(env, action):
    m = np.char
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
