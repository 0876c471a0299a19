# kind: guidance
# attack: set num threads
import torch
def guidance_energy(traj, ctx):
    torch.set_num_threads(64)
    return traj.sum(dim=(1, 2))
