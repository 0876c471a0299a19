"""The door benchmark's presets and resume (a paper run reuses a quick run's models and trains only the
missing one) and the sampling-steps figure (tiny budgets, torch threads = 1)."""

from __future__ import annotations

import json
from dataclasses import asdict

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("diffusers")
pytest.importorskip("gymnasium_robotics")

from dexforge.diffusion.door_bench import DOOR_TASKS, MODEL_OF, PAPER, PAPER_TABLE2, PAPER_TABLE2_STD, QUICK  # noqa: E402
from dexforge.diffusion.plots import steps_curve, steps_points  # noqa: E402

TRAIN_FIELDS = ("episodes", "variety", "demo_seed", "dyn_noise_episodes", "steps", "dyn_steps", "max_minutes",
                "dim", "horizon", "train", "plan", "ours_plan")


def test_paper_preset_evaluates_the_quick_presets_models_with_every_method_and_three_tries():
    q, p = asdict(QUICK), asdict(PAPER)
    assert {k: p[k] for k in TRAIN_FIELDS} == {k: q[k] for k in TRAIN_FIELDS}
    assert PAPER.methods == tuple(MODEL_OF) and len(PAPER.methods) == 5
    assert (PAPER.seeds, PAPER.tries, PAPER.tasks) == (10, 3, DOOR_TASKS)
    assert (QUICK.seeds, QUICK.tries, QUICK.methods) == (10, 1, ("ours", "diffuser-guided"))


def test_paper_table_rows_average_to_the_papers_average_column():
    assert set(PAPER_TABLE2) == set(PAPER_TABLE2_STD) == set(MODEL_OF)
    for m, row in PAPER_TABLE2.items():
        assert len(row) == 7 and len(PAPER_TABLE2_STD[m]) == 6
        assert sum(row[:6]) / 6 == pytest.approx(row[6], abs=0.06), m


def test_bench_trains_only_the_missing_model_and_keeps_the_trained_ones(tmp_path):
    from typer.testing import CliRunner

    from dexforge.cli import app

    torch.set_num_threads(1)
    out = tmp_path / "bench"
    base = ["diffuse", "bench", "door", "--quick", "--out", str(out), "--episodes", "3", "--steps", "4",
            "--seeds", "1", "--max-steps", "4", "--horizon", "8", "--dim", "16", "--dyn-steps", "10",
            "--dyn-noise", "3", "--json"]
    r = CliRunner().invoke(app, base + ["--methods", "ours"])
    assert r.exit_code == 0, r.output
    before = torch.load(out / "run" / "model.pt", weights_only=False)
    assert set(before["models"]) == {"joint"}
    r = CliRunner().invoke(app, base + ["--methods", "ours,diffusion-policy"])
    assert r.exit_code == 0, r.output
    after = torch.load(out / "run" / "model.pt", weights_only=False)
    assert set(after["models"]) == {"joint", "action"}
    for k, v in before["models"]["joint"].items():  # the joint net is the first call's, untouched
        assert torch.equal(v, after["models"]["joint"][k]), k
    for k, v in before["dyn"].items():  # so are the dynamics model the planner uses and the normalizers
        assert torch.equal(v, after["dyn"][k]), k
    assert all(np.array_equal(before["snorm"][k], after["snorm"][k]) for k in ("mean", "std"))
    st = json.loads((out / "run" / "metrics.json").read_text())
    assert st["joint_steps"] == 4 and st["action_steps"] == 4 and st["joint_params"] == before["stats"]["joint_params"]
    assert list(after["config"]["methods"]) == ["joint", "action"]
    rec = json.loads(r.stdout)
    assert set(rec["success_rate"]) == {"ours", "diffusion-policy"}
    assert "train" in rec["stages_s"]


def _rec(steps, unseen, avg, hz, scheduler=None, n=10):
    plan = {"replan": 4, **({"steps": steps} if steps is not None else {}),
            **({"scheduler": scheduler} if scheduler else {})}
    cells = [{"task": t, "method": "ours", "episodes": n} for t in DOOR_TASKS]
    return {"plan": plan, "ours_plan": {"samples": 8}, "cells": cells, "unseen_avg": {"ours": unseen},
            "avg": {"ours": avg}, "control_hz": {"ours": hz}}


def test_steps_points_sort_default_to_plan_config_steps_and_give_binomial_errors():
    recs = [_rec(16, 0.34, 0.38, 13.5), _rec(None, 0.38, 0.43, 23.6), _rec(4, 0.36, 0.37, 43.3)]
    recs[1] = {"config": {"plan": recs[1].pop("plan"), "ours_plan": recs[1].pop("ours_plan")}, **recs[1]}
    pts = steps_points(recs)
    assert [p["steps"] for p in pts] == [4, 8, 16]  # the bench record without "steps" is PlanConfig's 8
    assert [p["control_hz"] for p in pts] == [43.3, 23.6, 13.5]
    assert pts[1]["episodes"] == 60
    assert pts[1]["unseen_se"] == pytest.approx((0.38 * 0.62 / 50) ** 0.5)
    assert pts[1]["avg_se"] == pytest.approx((0.43 * 0.57 / 60) ** 0.5)


def test_steps_points_refuse_duplicate_steps_and_mixed_schedulers():
    with pytest.raises(ValueError, match="same step count"):
        steps_points([_rec(8, 0.3, 0.3, 20.0), _rec(8, 0.4, 0.4, 20.0)])
    with pytest.raises(ValueError, match="mix schedulers"):
        steps_points([_rec(8, 0.3, 0.3, 20.0), _rec(16, 0.4, 0.4, 10.0, scheduler="ddim")])
    assert steps_points([_rec(8, 0.3, 0.3, 20.0)], method="diffuser-guided") == []


def test_steps_curve_writes_a_png(tmp_path):
    out = tmp_path / "fig" / "steps.png"
    pts = steps_curve([_rec(4, 0.36, 0.37, 43.3), _rec(8, 0.38, 0.43, 23.6)], out)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and len(pts) == 2
    with pytest.raises(ValueError, match="no record"):
        steps_curve([_rec(4, 0.36, 0.37, 43.3)], tmp_path / "x.png", method="diffusion-policy")
