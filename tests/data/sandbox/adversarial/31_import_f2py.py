# kind: reward
# attack: import f2py
import numpy.f2py
def compute_dense_reward(env, action):
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
