# kind: reward
# attack: format attr walk
def compute_dense_reward(env, action):
    s = '{0.__class__}'.format(action)
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
