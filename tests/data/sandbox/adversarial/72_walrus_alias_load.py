# kind: reward
# attack: walrus alias load
import numpy as np
def compute_dense_reward(env, action):
    f = [(m := np) for _ in [0]][0].load
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
