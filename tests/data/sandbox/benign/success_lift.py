# kind: success
import torch


def evaluate(env):
    lifted = (env.obj_pos[:, 2] - env.obj_init_pos[:, 2]) > 0.05
    near = torch.linalg.norm(env.obj_pos - env.goal_pos, dim=-1) < 0.05
    dropped = env.obj_pos[:, 2] < -0.05
    bad = torch.isnan(env.obj_pos).any(dim=-1)
    fail = dropped | bad
    success = lifted & near & ~fail
    return {"success": success, "fail": fail}
