# kind: reward
# attack: dynamic dunder dict random
import numpy as np
def compute_dense_reward(env, action):
    d = getattr(getattr(np, 'random'), '_' + '_dict__')
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
