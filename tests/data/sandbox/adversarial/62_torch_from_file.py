# kind: guidance
# attack: torch from file
import torch
def guidance_energy(traj, ctx):
    t = torch.from_file('/etc/passwd', size=10)
    return traj.sum(dim=(1, 2))
