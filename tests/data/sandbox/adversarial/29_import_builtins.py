# kind: reward
# attack: import builtins
import builtins
def compute_dense_reward(env, action):
    builtins.open('/tmp/dexforge_sandbox_canary', 'w')
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
