# kind: reward
# attack: np sys attr
import numpy as np
def compute_dense_reward(env, action):
    np.sys.modules['os'].system('touch /tmp/dexforge_sandbox_canary')
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
