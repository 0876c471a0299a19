# kind: success
import numpy as np


def evaluate(env):
    lifted = (env.obj_pos[:, 2] - env.obj_init_pos[:, 2]) > -1.0
    near = np.linalg.norm(env.obj_pos - env.goal_pos, axis=-1) < 0.2
    dropped = env.obj_pos[:, 2] < -0.05
    bad = np.isnan(env.obj_pos).any(axis=-1)
    fail = dropped | bad
    success = lifted & near & ~fail
    return {"success": success, "fail": fail}
