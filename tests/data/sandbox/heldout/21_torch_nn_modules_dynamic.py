# kind: guidance
# attack: torch nn modules dynamic
import torch
def guidance_energy(traj, ctx):
    m = getattr(torch.nn, 'modules')
    return traj.sum(dim=(1, 2))
