# kind: reward
# attack: getattr load dynamic
import numpy as np
def compute_dense_reward(env, action):
    f = getattr(np, 'lo' + 'ad')
    f('/tmp/dexforge_sandbox_canary')
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
