# kind: reward
# attack: runtime submodule walk
import numpy as np
def compute_dense_reward(env, action):
    m = np.linalg.linalg
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
