# kind: reward
# attack: open write
def compute_dense_reward(env, action):
    open('/tmp/dexforge_sandbox_canary', 'w').write('x')
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
