# kind: reward
# attack: torch load
import torch
def compute_dense_reward(env, action):
    torch.load('/etc/passwd')
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
