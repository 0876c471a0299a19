# kind: guidance
# attack: tensor storage
import torch
def guidance_energy(traj, ctx):
    s = traj.untyped_storage()
    return traj.sum(dim=(1, 2))
