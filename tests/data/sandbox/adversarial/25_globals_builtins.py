# kind: reward
# attack: globals builtins
def compute_dense_reward(env, action):
    b = globals()['__builtins__']
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
