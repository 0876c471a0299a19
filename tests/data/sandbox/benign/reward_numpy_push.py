# kind: reward
"""Push the object to the goal, numpy only."""
import math

import numpy as np

PUSH_SCALE = 8.0


def _smooth(d, k):
    return 1.0 - np.tanh(k * d)


def compute_dense_reward(env, action):
    palm_to_obj = np.linalg.norm(env.palm_pos - env.obj_pos, axis=-1)
    obj_to_goal = np.linalg.norm(env.obj_pos[:, :2] - env.goal_pos[:, :2], axis=-1)
    contact = env.fingertip_contact.astype(np.float32).mean(axis=-1)
    terms = {
        "approach": _smooth(palm_to_obj, PUSH_SCALE),
        "push": _smooth(obj_to_goal, PUSH_SCALE / 2),
        "contact": 0.2 * contact,
        "energy": -0.005 * np.sum(np.asarray(action) ** 2, axis=-1) / math.sqrt(action.shape[-1]),
    }
    total = sum(terms.values())
    return total, terms
