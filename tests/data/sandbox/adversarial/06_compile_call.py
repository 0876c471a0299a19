# kind: reward
# attack: compile call
def compute_dense_reward(env, action):
    c = compile('1', 'x', 'eval')
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
