"""VLM-CEM goal poses (CoDex A.3) and the search loop the PIVOT baselines share.

Every method proposes a batch of tool poses per round, renders each candidate, asks ``goal_score`` to rate
the batch (images + the table penetration of each, as the prompt states), and refits its sampler:

* ``vlm-cem`` -- x = (yaw, pitch, roll in deg, tx, ty, tz in m): the tool is rotated by R(x) (world frame)
  from its current orientation and translated so its effect point lands on ``goal + t``; a Gaussian over x
  is refit on the elites (top ``elite_frac``) each round: ``iterations`` x ``candidates`` (6 x 10);
* ``vlm-cem-directional`` -- orientation unchanged; only a translation along the functional axis:
  effect point = ``goal + s * axis``, one Gaussian over s;
* ``pivot-se3`` / ``pivot-translation`` (``goals.pivot``) -- T_cand = T_current o T_delta.

The model's scores are untrusted: the reply is parsed defensively (every id present, a number in [0, 1])
and re-asked with the error. The best-scored candidate over all rounds is the goal.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import mujoco
import numpy as np

from dexforge.fm import ask_json
from dexforge.goals.scoring import GoalContext, ScoreWeights, candidate_geometry
from dexforge.utils.quat import quat_from_euler_xyz, quat_mul, quat_rotate

METHODS = ("vlm-cem", "vlm-cem-directional", "pivot-se3", "pivot-translation")


@dataclass(frozen=True)
class CEMConfig:
    """Goal search budget and sampler settings."""

    iterations: int = 6
    """Rounds (paper: 6)."""
    candidates: int = 10
    """Candidates per round (paper: 10)."""
    elite_frac: float = 0.3
    """Fraction of a round refit on."""
    rot_std_deg: float = 40.0
    """Initial standard deviation of each rotation parameter (deg)."""
    trans_std: float = 0.03
    """Initial standard deviation of each translation parameter (m)."""
    min_std_frac: float = 0.1
    """Standard deviations never shrink below this fraction of their initial value."""
    camera: str = "task_view"
    """Camera the candidates are rendered from."""
    weights: ScoreWeights = field(default_factory=ScoreWeights)
    """Offline geometric scorer parameters (sent as context; a VLM judges the images)."""


@dataclass
class GoalResult:
    """The chosen goal pose and the search history."""

    method: str
    pos: np.ndarray  # [3] tool position
    quat: np.ndarray  # [4] tool orientation
    score: float
    geometry: dict
    rounds: list[list[dict]]
    """Per round, per candidate: params, score, description, geometry."""
    images: list[np.ndarray] = field(default_factory=list)
    """One contact sheet [H, W * k, 3] per round (for the report)."""

    def as_dict(self) -> dict:
        return {"method": self.method, "pos": self.pos.round(5).tolist(), "quat": self.quat.round(5).tolist(),
                "score": self.score, "geometry": self.geometry, "rounds": self.rounds}


def pose_effect_at(ctx: GoalContext, quat: np.ndarray, eff_target: np.ndarray) -> np.ndarray:
    """Tool position that puts the effect point at ``eff_target`` with orientation ``quat``."""
    return eff_target - quat_rotate(quat, ctx.p_eff_obj)


def rot_deg(yaw: float, pitch: float, roll: float) -> np.ndarray:
    """Quaternion of extrinsic roll (x), pitch (y), yaw (z), degrees in."""
    return quat_from_euler_xyz(np.radians(roll), np.radians(pitch), np.radians(yaw))


def cem_pose(ctx: GoalContext, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """VLM-CEM: x = (yaw, pitch, roll, tx, ty, tz)."""
    q = quat_mul(rot_deg(*x[:3]), ctx.start_quat)
    return pose_effect_at(ctx, q, ctx.goal + x[3:6]), q


def directional_pose(ctx: GoalContext, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """VLM-CEM (Directional): x = (s,), effect point = goal + s * functional axis; orientation unchanged."""
    axis = quat_rotate(ctx.start_quat, ctx.axis_obj)
    return pose_effect_at(ctx, ctx.start_quat, ctx.goal + x[0] * axis), ctx.start_quat


Sampler = Callable[[np.random.Generator, int], np.ndarray]


class Gaussian:
    """Diagonal Gaussian sampler refit on elites (the CEM update), std floored."""

    def __init__(self, mean: np.ndarray, std: np.ndarray, min_frac: float):
        self.mean, self.std = np.asarray(mean, float), np.asarray(std, float)
        self.floor = self.std * min_frac

    def sample(self, rng: np.random.Generator, k: int) -> np.ndarray:
        return self.mean + rng.normal(size=(k, len(self.mean))) * self.std  # [k, D]

    def refit(self, xs: np.ndarray, scores: np.ndarray, elite_frac: float) -> None:
        n = max(1, int(round(elite_frac * len(xs))))
        elite = xs[np.argsort(-scores)[:n]]
        self.mean = elite.mean(0)
        self.std = np.maximum(elite.std(0), self.floor)


def score_batch(client, task: str, object_name: str, geoms: list[dict], images: list[np.ndarray],
                weights: ScoreWeights, round_index: int) -> list[tuple[float, str]]:
    """Ask ``goal_score`` for one batch; validated: every candidate id with a score in [0, 1]."""
    k = len(geoms)
    table = "\n".join(f"{i + 1}: {g['table_penetration']:.4f}" for i, g in enumerate(geoms))

    def check(ans) -> None:
        if not isinstance(ans, dict):
            raise ValueError("answer must be a JSON object keyed by candidate id")
        for i in range(1, k + 1):
            v = ans.get(str(i))
            if not isinstance(v, dict) or not isinstance(v.get("score"), (int, float)):
                raise ValueError(f'candidate "{i}" needs {{"score": <0..1>, "description": "..."}}')
            if not 0.0 <= float(v["score"]) <= 1.0:
                raise ValueError(f'candidate "{i}": score {v["score"]} is outside [0, 1]')

    ans = ask_json(client, "goal_score", {"task": task, "object_name": object_name, "num_candidates": k,
                                          "penetration_table": table}, images=images, validate=check,
                   context={"candidates": geoms, "weights": weights.as_dict()}, sample=round_index)
    return [(float(ans[str(i)]["score"]), str(ans[str(i)].get("description", ""))[:200]) for i in range(1, k + 1)]


def _label(img: np.ndarray, n: int) -> np.ndarray:
    """Mark candidate ``n`` with n small white squares in the lower-right corner (a VLM-readable tally)."""
    out = img.copy()
    h, w = out.shape[:2]
    for j in range(n):
        x0 = w - 8 - 7 * (j % 10)
        y0 = h - 8 - 7 * (j // 10)
        out[y0 : y0 + 5, x0 : x0 + 5] = 255
    return out


def search(client, task: str, object_name: str, built, renderer, tool: str, ctx: GoalContext, method: str,
           cfg: CEMConfig | None = None, *, seed: int = 0) -> GoalResult:
    """Run goal search ``method`` (one of :data:`METHODS`) and return the best candidate."""
    from dexforge.goals import pivot

    cfg = cfg or CEMConfig()
    if method not in METHODS:
        raise ValueError(f"unknown goal method '{method}' (choose from {', '.join(METHODS)})")
    rng = np.random.default_rng(seed)
    r, t = cfg.rot_std_deg, cfg.trans_std
    if method == "vlm-cem":
        dist, to_pose = Gaussian(np.zeros(6), np.array([r, r, r, t, t, t]), cfg.min_std_frac), cem_pose
    elif method == "vlm-cem-directional":
        dist, to_pose = Gaussian(np.zeros(1), np.array([2 * t]), cfg.min_std_frac), directional_pose
    else:
        dist, to_pose = pivot.sampler(method, ctx, cfg)
    data = mujoco.MjData(built.model)
    data.qpos[:] = built.init_qpos
    best: tuple[float, np.ndarray, np.ndarray, dict] | None = None
    rounds, sheets = [], []
    for it in range(cfg.iterations):
        xs = dist.sample(rng, cfg.candidates)  # [K, D]
        poses = [to_pose(ctx, x) for x in xs]
        geoms, imgs = [], []
        for i, (p, q) in enumerate(poses):
            geoms.append(candidate_geometry(built, data, tool, ctx, p, q))
            imgs.append(_label(renderer.rgb(data, cfg.camera), i + 1))
        scored = score_batch(client, task, object_name, geoms, imgs, cfg.weights, it)
        scores = np.array([s for s, _ in scored])
        rounds.append([{"params": x.round(4).tolist(), "score": s, "description": d, "geometry": g}
                       for x, (s, d), g in zip(xs, scored, geoms, strict=True)])
        sheets.append(np.concatenate(imgs[: min(5, len(imgs))], axis=1))
        i = int(np.argmax(scores))
        if best is None or scores[i] > best[0]:
            best = (float(scores[i]), poses[i][0], poses[i][1], geoms[i])
        if method.startswith("pivot"):
            pivot.refit(dist, xs[i])
        else:
            dist.refit(xs, scores, cfg.elite_frac)
    assert best is not None
    return GoalResult(method, np.asarray(best[1]), np.asarray(best[2]), best[0], best[3], rounds, sheets)


__all__ = ["METHODS", "CEMConfig", "GoalResult", "Gaussian", "cem_pose", "directional_pose", "score_batch",
           "search"]
