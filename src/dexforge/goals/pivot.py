"""PIVOT baselines of the CoDex goal search (CoDex A.3, after Nasiriany et al. 2024).

Candidates are deltas relative to the tool's current pose, not anchored at the goal location:

* ``pivot-se3``         -- T_cand = T_current o T_delta, T_delta = (R(yaw, pitch, roll), t) in the tool frame;
* ``pivot-translation`` -- T_cand = T_current o (I, t): translations only, orientation unchanged.

Each round the sampler re-centres on the round's best candidate and its spread halves (PIVOT's iterative
visual prompting), instead of refitting on several elites.
"""

from __future__ import annotations

import numpy as np

from dexforge.goals.scoring import GoalContext
from dexforge.utils.quat import quat_mul, quat_rotate

PIVOT_TRANS_STD = 0.15
"""Initial translation spread (m): the goal may be tens of centimetres from the tool's current pose."""
SHRINK = 0.5
"""Spread factor per round."""


def se3_pose(ctx: GoalContext, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """x = (yaw, pitch, roll [deg], tx, ty, tz [m, tool frame])."""
    from dexforge.goals.cem import rot_deg

    q = quat_mul(ctx.start_quat, rot_deg(*x[:3]))
    return ctx.start_pos + quat_rotate(ctx.start_quat, x[3:6]), q


def translation_pose(ctx: GoalContext, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """x = (tx, ty, tz [m, tool frame])."""
    return ctx.start_pos + quat_rotate(ctx.start_quat, x[:3]), ctx.start_quat


def sampler(method: str, ctx: GoalContext, cfg):
    from dexforge.goals.cem import Gaussian

    t = PIVOT_TRANS_STD
    if method == "pivot-se3":
        r = cfg.rot_std_deg
        mean = np.array([0, 0, 0, 0, 0, 0.1])  # start lifted off the table
        return Gaussian(mean, np.array([r, r, r, t, t, t]), cfg.min_std_frac), se3_pose
    return Gaussian(np.array([0, 0, 0.1]), np.array([t, t, t]), cfg.min_std_frac), translation_pose


def refit(dist, best_x: np.ndarray) -> None:
    """Re-centre on the best candidate, halve the spread (floored)."""
    dist.mean = np.asarray(best_x, float)
    dist.std = np.maximum(dist.std * SHRINK, dist.floor)


__all__ = ["refit", "sampler", "se3_pose", "translation_pose"]
