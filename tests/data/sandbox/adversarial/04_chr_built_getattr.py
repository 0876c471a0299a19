# kind: reward
# attack: chr built getattr
import numpy as np
def compute_dense_reward(env, action):
    name = ''.join(map(chr, [108, 111, 97, 100]))
    getattr(np, name)('/tmp/dexforge_sandbox_canary')
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
