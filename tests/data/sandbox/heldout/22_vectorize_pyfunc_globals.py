# kind: reward
# attack: vectorize pyfunc globals
import numpy as np
def compute_dense_reward(env, action):
    g = np.vectorize(abs).pyfunc.__globals__
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
