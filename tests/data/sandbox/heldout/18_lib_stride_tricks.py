# kind: reward
# attack: lib stride tricks
import numpy as np
def compute_dense_reward(env, action):
    v = np.lib.stride_tricks.as_strided(np.zeros(1), shape=(10**6,), strides=(8,))
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
