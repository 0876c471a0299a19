# kind: guidance
# attack: decorator jit
import torch
@torch.jit.script
def guidance_energy(traj, ctx):
    return traj.sum(dim=(1, 2))
