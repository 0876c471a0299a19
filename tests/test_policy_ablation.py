"""The prior ablation (``bench/bench_ppo.py --prior-ablation``): one row per RL stage and prior, prior alone and
after PPO on the same worlds; the oracle residual of two identical priors is zero."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

pytest.importorskip("ompl")

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))


def test_prior_ablation_rows_on_a_tiny_budget(tmp_path):
    from bench_ppo import prior_ablation
    from test_policy_chain import _cabinet

    task = _cabinet(tmp_path, {"object_pos": 0.0, "object_yaw": 0.0, "robot_qpos": 0.0})
    out = prior_ablation(["--task-dir", str(task), "--stages", "1", "--priors", "tuned,generic,none", "--oracle",
                          "--num-envs", "2", "--pool", "2", "--episodes", "2", "--budgets", "32", "--no-trial-run",
                          "--work", str(tmp_path / "work"), "--out", str(tmp_path / "rows.json")])
    assert (tmp_path / "rows.json").is_file()
    rows = out["rows"]
    assert [(r["stage"], r["prior"]) for r in rows] == [("01_grasp_cabinet", p) for p in ("tuned", "generic", "none")]
    tuned, generic, none = rows
    for r in (tuned, generic):
        assert r["worlds"] == 2 and r["env_steps"] == 32 and r["residual_scale"] == [0.02, 0.15]
        assert r["delta"] == pytest.approx(r["after_ppo"] - r["prior_alone"])
    # PPO alone: no prior to compare with, the stage keeps its decomposed control mode
    assert none["prior_alone"] is None and none["delta"] is None and none["control_mode"] == "hand"
    # a door-handle grasp has no per-task constants: the generic prior is the tuned one, so the residual that
    # turns one into the other is zero and reproduces the same successes
    assert generic["prior_alone"] == tuned["prior_alone"] == 1.0
    assert generic["oracle"] == [{"residual_scale": [0.02, 0.15], "success": generic["prior_alone"],
                                  "gap_max_rad": 0.0}]
    assert "oracle" not in tuned
