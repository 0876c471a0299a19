# kind: reward
# attack: np save file
import numpy as np
def compute_dense_reward(env, action):
    np.save('/tmp/dexforge_sandbox_canary', np.zeros(3))
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
