# kind: reward
# attack: import ctypes
import ctypes
def compute_dense_reward(env, action):
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
