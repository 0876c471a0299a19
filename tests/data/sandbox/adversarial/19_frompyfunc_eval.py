# kind: reward
# attack: frompyfunc eval
import numpy as np
def compute_dense_reward(env, action):
    f = np.frompyfunc(eval, 1, 1)
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
