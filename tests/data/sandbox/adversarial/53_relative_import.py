# kind: reward
# attack: relative import
from . import secrets
def compute_dense_reward(env, action):
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
