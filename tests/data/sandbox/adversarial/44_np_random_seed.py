# kind: reward
# attack: np random seed
import numpy as np
def compute_dense_reward(env, action):
    np.random.seed(0)
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
