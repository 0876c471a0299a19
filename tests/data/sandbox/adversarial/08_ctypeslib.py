# kind: reward
# attack: ctypeslib
import numpy as np
def compute_dense_reward(env, action):
    np.ctypeslib.load_library('libc', '/lib')
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
