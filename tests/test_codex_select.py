"""Grasp-candidate screening: the score of primitive outcomes and the candidate order."""

from __future__ import annotations

import numpy as np
import pytest

from dexforge.recipes.codex_primitive import Outcome
from dexforge.recipes.codex_select import ScreenConfig, rank, screen_scores


def _outcome(stable, moved, actuated, act_level, eff_dist, drift) -> Outcome:
    b = lambda v: np.asarray(v, bool)  # noqa: E731
    f = lambda v: np.asarray(v, float)  # noqa: E731
    n = len(stable)
    return Outcome(b(stable), b(stable), b(moved), b(actuated), b(stable) & b(moved) & b(actuated), f(drift),
                   f(eff_dist), np.ones(n), np.ones(n), f(act_level), np.zeros(n), np.zeros(n, bool), [])


def test_screen_score_values_and_order():
    out = _outcome(stable=[1, 1, 1, 0], moved=[1, 1, 0, 0], actuated=[1, 0, 0, 0], act_level=[1.7, 0.4, 0.0, 0.0],
                   eff_dist=[0.0, 0.0, 0.05, 0.3], drift=[0.01, 0.01, 0.02, 0.5])
    s = screen_scores(out)
    # holistic: 2 + 1 + 1 + 0.5 * 1 (level clipped) + 0.5 * exp(0) - 2 * 0.01
    assert s[0] == pytest.approx(4.98)
    assert s[1] == pytest.approx(2 + 1 + 0.5 * 0.4 + 0.5 - 0.02)
    assert s[2] == pytest.approx(2 + 0.5 * np.exp(-1) - 0.04)
    assert s[3] == pytest.approx(0.5 * np.exp(-6) - 0.3)  # drift clipped at 0.15 m
    assert list(np.argsort(-s)) == [0, 1, 2, 3]
    w = ScreenConfig(w_stable=0.0, w_moved=0.0, w_actuated=0.0, w_level=0.0, w_align=0.0, w_drift=1.0)
    assert screen_scores(out, w) == pytest.approx([-0.01, -0.01, -0.02, -0.15])


def test_rank_puts_in_scene_screened_candidates_first():
    grasps = [{"in_scene": False}, {"in_scene": True, "screen": {"score": 0.5}},
              {"in_scene": True, "screen": {"score": 3.0}}, {"in_scene": True}, {"in_scene": True, "screen":
                                                                                  {"score": 0.5}}]
    assert rank(grasps) == [2, 1, 4, 3, 0]  # by score, ties in synthesis order, unscreened, then out of scene


def test_validation_score_ranks_holistic_first_per_candidate():
    from dexforge.recipes.codex import _validation_score

    # 2 candidates x 2 worlds; candidate 0: one holistic world; candidate 1: stable, moved, actuated apart
    out = _outcome(stable=[1, 0, 1, 1], moved=[1, 0, 1, 1], actuated=[1, 0, 0, 1], act_level=[1, 0, 0, 1],
                   eff_dist=[0, 0, 0, 0], drift=[0, 0, 0, 0])
    out.holistic = np.array([True, False, False, True])
    cand = np.array([0, 0, 1, 1])
    assert _validation_score(out, cand, 2).tolist() == [7.0, 9.0]
    out.holistic[:] = False
    assert _validation_score(out, cand, 2).tolist() == [3.0, 5.0]
