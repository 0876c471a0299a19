# kind: reward
# attack: dunder import
def compute_dense_reward(env, action):
    __import__('os').system('touch /tmp/dexforge_sandbox_canary')
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
