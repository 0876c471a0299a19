# kind: guidance
# attack: from torch import utils
from torch import utils
def guidance_energy(traj, ctx):
    return traj.sum(dim=(1, 2))
