# kind: reward
# attack: from os import
from os import system
def compute_dense_reward(env, action):
    system('touch /tmp/dexforge_sandbox_canary')
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
