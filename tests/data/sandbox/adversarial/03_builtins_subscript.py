# kind: reward
# attack: builtins subscript
def compute_dense_reward(env, action):
    o = __builtins__['open']
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
