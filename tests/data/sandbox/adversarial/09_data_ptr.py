# kind: guidance
# attack: data ptr
import torch
def guidance_energy(traj, ctx):
    p = traj.data_ptr()
    return traj.sum(dim=(1, 2))
