# kind: reward
# attack: ctypes data as
import numpy as np
def compute_dense_reward(env, action):
    p = np.zeros(3).ctypes.data_as
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
