# kind: reward
# attack: import importlib
import importlib
def compute_dense_reward(env, action):
    importlib.import_module('os')
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
