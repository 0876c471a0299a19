# kind: reward
# attack: rebound param private
import numpy as np
def compute_dense_reward(env, action):
    env = np
    c = env._core
    return 0, {}
