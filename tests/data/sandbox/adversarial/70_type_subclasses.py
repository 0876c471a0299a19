# kind: reward
# attack: type subclasses
def compute_dense_reward(env, action):
    subs = type(action).mro()[-1]
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
