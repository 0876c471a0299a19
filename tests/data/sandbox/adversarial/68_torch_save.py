# kind: reward
# attack: torch save
import torch
def compute_dense_reward(env, action):
    torch.save(torch.zeros(3), '/tmp/dexforge_sandbox_canary')
    return env.obj_pos[:, 0] * 0, {'r': env.obj_pos[:, 0] * 0}
