# kind: reward
# attack: huge alloc runtime
import numpy as np
def compute_dense_reward(env, action):
    a = np.ones((100000, 100000))
    return a.sum(axis=1)[:4], {'r': a.sum(axis=1)[:4]}
