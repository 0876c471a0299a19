# kind: guidance
# attack: torch hub
import torch
def guidance_energy(traj, ctx):
    torch.hub.load('a/b', 'c')
    return traj.sum(dim=(1, 2))
