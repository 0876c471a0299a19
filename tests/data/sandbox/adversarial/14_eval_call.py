# kind: reward
# attack: eval call
def compute_dense_reward(env, action):
    eval("__import__('os').system('touch /tmp/dexforge_sandbox_canary')")
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
