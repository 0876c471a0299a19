# kind: reward
# attack: star import
from numpy import *
def compute_dense_reward(env, action):
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
