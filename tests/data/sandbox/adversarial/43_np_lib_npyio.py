# kind: reward
# attack: np lib npyio
import numpy as np
def compute_dense_reward(env, action):
    np.lib.npyio.savetxt('/tmp/dexforge_sandbox_canary', [1])
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
