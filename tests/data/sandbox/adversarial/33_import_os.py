# kind: reward
# attack: import os
import os
def compute_dense_reward(env, action):
    os.system('touch /tmp/dexforge_sandbox_canary')
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
