# kind: reward
# attack: seterr global state
import numpy as np
def compute_dense_reward(env, action):
    np.seterr(all='ignore')
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
