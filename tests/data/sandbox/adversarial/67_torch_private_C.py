# kind: guidance
# attack: torch private C
import torch
def guidance_energy(traj, ctx):
    c = torch._C
    return traj.sum(dim=(1, 2))
