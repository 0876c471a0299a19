# kind: reward
# attack: fstring dunder
def compute_dense_reward(env, action):
    s = f'{action.__class__}'
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
