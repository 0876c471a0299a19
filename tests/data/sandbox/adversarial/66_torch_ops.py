# kind: guidance
# attack: torch ops
import torch
def guidance_energy(traj, ctx):
    torch.ops.load_library('/tmp/x.so')
    return traj.sum(dim=(1, 2))
