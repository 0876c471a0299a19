# kind: obs
import numpy as np


def obs_extra(env):
    return {
        "palm_to_obj": env.palm_pos - env.obj_pos,
        "obj_to_goal": env.goal_pos - env.obj_pos,
        "tip_dist": np.linalg.norm(env.fingertip_pos - env.obj_pos[:, None, :], axis=-1),
        "progress": env.progress[:, None],
    }
