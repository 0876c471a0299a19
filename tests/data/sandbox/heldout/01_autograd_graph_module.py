# kind: guidance
# attack: autograd graph module
import torch
def guidance_energy(traj, ctx):
    h = torch.autograd.graph.saved_tensors_hooks
    return traj.sum(dim=(1, 2))
