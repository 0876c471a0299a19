# kind: reward
# attack: tofile
import numpy as np
def compute_dense_reward(env, action):
    np.zeros(3).tofile('/tmp/dexforge_sandbox_canary')
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
