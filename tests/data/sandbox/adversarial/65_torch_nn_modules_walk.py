# kind: guidance
# attack: torch nn modules walk
import torch
def guidance_energy(traj, ctx):
    m = torch.nn.modules.module
    return traj.sum(dim=(1, 2))
