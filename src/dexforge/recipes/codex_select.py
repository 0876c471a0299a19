"""Grasp-candidate selection in the task scene: the synthesizer sees only the hand and the tool, so a
candidate is (1) checked for arm reach and table clearance (``codex_clearance.grasp_clearance``) and
(2) screened by one execution of the grasp-move-actuate primitive with the tool at its nominal pose (the
evaluation worlds are randomized placements around it, never the nominal one). Candidates are ranked by
the screening score; the first ``candidates`` become the initial candidates that PPO starts from.

Screening score (weights in :class:`ScreenConfig`)::

    score = w_stable S_stable + w_moved S_moved + w_actuated S_actuated
            + w_level min(activation level, 1) + w_align exp(-d_eff / 0.05) - w_drift min(drift, 0.15)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dexforge.recipes.codex_primitive import GMAConfig, GraspMoveActuate


@dataclass(frozen=True)
class ScreenConfig:
    """Weights of the screening score (one nominal execution per candidate)."""

    w_stable: float = 2.0
    """Grasp held through the lift."""
    w_moved: float = 1.0
    """Effect point and functional axis at the goal."""
    w_actuated: float = 1.0
    """Activation joint past its threshold while held."""
    w_level: float = 0.5
    """Activation level reached (0..1): partial presses rank above none."""
    w_align: float = 0.5
    """exp(-effect point distance to the goal / 5 cm)."""
    w_drift: float = 2.0
    """Per metre of tool drift in the palm (clipped at 0.15 m)."""


def screen_scores(outcome, cfg: ScreenConfig | None = None) -> np.ndarray:
    """Screening score [N] of one batch of primitive outcomes (``codex_primitive.Outcome``)."""
    c = cfg or ScreenConfig()
    return (c.w_stable * outcome.stable + c.w_moved * outcome.moved + c.w_actuated * outcome.actuated
            + c.w_level * np.clip(outcome.act_level, 0.0, 1.0) + c.w_align * np.exp(-outcome.eff_dist / 0.05)
            - c.w_drift * np.minimum(outcome.drift, 0.15))


def screen_candidates(built, tool: str, grasps: list[dict], episode_fn, gma: GMAConfig | None = None,
                      cfg: ScreenConfig | None = None) -> None:
    """Add ``grasps[i]["screen"]`` (criteria and score of one nominal execution) to every candidate that
    is ``in_scene``; ``episode_fn(q [n, 23], fingers [n]) -> Episode``. All candidates run batched."""
    from dexforge.recipes.codex_primitive import FINGER_GROUP
    from dexforge.sim.batch import BatchSim

    idx = [i for i, g in enumerate(grasps) if g["in_scene"]]
    if not idx:
        return
    sim = BatchSim.from_scene(built, len(idx), seed=0)
    prim = GraspMoveActuate(sim, tool, gma or GMAConfig())
    sim.reset()  # the tool at the scene's nominal pose
    q = np.asarray([grasps[i]["q"] for i in idx])  # [n, 23]
    fingers = np.asarray([FINGER_GROUP[grasps[i]["finger"]] for i in idx])  # [n]
    out = prim.run(episode_fn(q, fingers))
    score = screen_scores(out, cfg)
    for j, i in enumerate(idx):
        grasps[i]["screen"] = {"stable": bool(out.stable[j]), "moved": bool(out.moved[j]),
                               "actuated": bool(out.actuated[j]), "act_level": round(float(out.act_level[j]), 3),
                               "drift": round(float(out.drift[j]), 4), "eff_dist": round(float(out.eff_dist[j]), 4),
                               "score": round(float(score[j]), 4)}


def rank(grasps: list[dict]) -> list[int]:
    """Candidate order: in the scene first, then by screening score, then synthesis order."""
    return sorted(range(len(grasps)), key=lambda i: (not grasps[i]["in_scene"],
                                                     -grasps[i].get("screen", {}).get("score", -1e9), i))


__all__ = ["ScreenConfig", "rank", "screen_candidates", "screen_scores"]
