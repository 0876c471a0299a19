# kind: reward
# attack: default arg side effect
import numpy as np
def compute_dense_reward(env, action, a=np.ones((100000, 100000))):
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
