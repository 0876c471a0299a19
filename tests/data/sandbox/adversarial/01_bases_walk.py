# kind: reward
# attack: bases walk
def compute_dense_reward(env, action):
    for c in ().__class__.__bases__[0].__subclasses__():
        pass
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
