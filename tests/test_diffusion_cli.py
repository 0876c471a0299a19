"""`dexforge diffuse demos → train → eval` end to end on tiny budgets (heuristic guidance backend)."""

from __future__ import annotations

import json

import pytest

pytest.importorskip("diffusers")
pytest.importorskip("gymnasium_robotics")

from typer.testing import CliRunner  # noqa: E402

from dexforge.cli import app  # noqa: E402


def test_diffuse_pipeline_tiny(tmp_path):
    import torch

    torch.set_num_threads(1)
    r = CliRunner()
    demos, run = tmp_path / "demos", tmp_path / "run"
    res = r.invoke(app, ["diffuse", "demos", "--env", "door", "--out", str(demos), "--episodes", "3",
                         "--keep-failures", "--json"])
    assert res.exit_code == 0, res.output
    stats = json.loads(res.stdout)
    assert stats["kept"] == 3 and stats["attempts"] == 3 and (demos / "demos.npz").exists()
    res = r.invoke(app, ["diffuse", "train", "--data", str(demos), "--out", str(run), "--steps", "5",
                         "--dyn-steps", "5", "--horizon", "8", "--dim", "16", "--methods", "joint,state", "--json"])
    assert res.exit_code == 0, res.output
    assert (run / "model.pt").exists() and json.loads(res.stdout)["windows"] > 0
    for method, guidance in (("ours", "model"), ("diffuser-guided", "hand")):
        res = r.invoke(app, ["diffuse", "eval", str(run), "--task", "door-open-30", "--method", method,
                             "--seeds", "1", "--steps", "2", "--max-steps", "14", "--guidance", guidance, "--json"])
        assert res.exit_code == 0, res.output
        out = json.loads(res.stdout)
        assert set(out) >= {"task", "method", "success_rate", "ghost_l2", "control_hz", "episodes"}
        assert out["task"] == "door-open-30" and out["method"] == method and out["episodes"] == 1
        assert 0.0 <= out["success_rate"] <= 1.0 and out["control_hz"] > 0 and out["ghost_l2"] >= 0
    assert (run / "guidance_door-open-30.py").read_text().count("def guidance_energy") == 1
    res = r.invoke(app, ["diffuse", "eval", str(run), "--task", "door-open-45"])
    assert res.exit_code != 0
    res = r.invoke(app, ["diffuse", "eval", str(run), "--task", "door-open-30", "--method", "diffusion-policy"])
    assert res.exit_code != 0  # no action-only model in this run: an actionable error, not a crash
