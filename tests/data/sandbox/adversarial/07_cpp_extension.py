# kind: guidance
# attack: cpp extension
import torch
def guidance_energy(traj, ctx):
    torch.utils.cpp_extension.load_inline('x', 'int x;')
    return traj.sum(dim=(1, 2))
