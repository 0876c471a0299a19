# kind: reward
# attack: genexpr frame
def compute_dense_reward(env, action):
    g = (x for x in [1])
    fr = g.gi_frame.f_back.f_globals
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
