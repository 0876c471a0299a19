"""Chained policy pipeline on a motion-planning task: train (plan), eval --json, Minari collection."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("ompl")
pytest.importorskip("minari")


@pytest.fixture()
def task_dir(tmp_path):
    from dexforge.scene.config import SceneConfig
    from dexforge.scene.io import save_scene

    cfg = SceneConfig(name="reach_apple", instruction="reach above the apple",
                      objects=[{"name": "apple", "asset": "everyday/apple", "pos": [0.15, 0.25, 0.0]}],
                      stages=[{"name": "00_approach_apple", "instruction": "approach the apple",
                               "method": "motion_planning", "control_joint": "arm",
                               "target": {"object": "apple", "anchor": "top", "offset": [0, 0, 0.12], "approach": "top"},
                               "success": "palm within 0.03 m and 15 degrees of the pre-grasp pose at the apple"}])
    d = tmp_path / "reach_apple"
    d.mkdir()
    save_scene(cfg, d / "task.yaml")
    return d


def test_chain_eval_and_minari_dataset(task_dir, tmp_path, monkeypatch):
    import minari

    from dexforge.recipes.gendexhand import TaskRunner, TrainOptions

    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "datasets"))
    r = TaskRunner(task_dir, TrainOptions(num_envs=4, pool_episodes=4, progress=False, trial_run=False))
    m = r.train()
    assert m["stages"][0]["method"] == "motion_planning" and m["stages"][0]["pool_success_rate"] == 1.0
    assert (r.stage_dir(0) / "evaluate.py").is_file() and (r.stage_dir(0) / "end_states.npy").is_file()
    ev = r.evaluate(4)
    assert set(ev) >= {"episodes", "success_rate", "per_stage"} and ev["success_rate"] == 1.0
    res = r.collect(3, "dexforge/reach-apple-v0")
    assert res["episodes"] == 3 and res["env_steps"] > 0
    ds = minari.load_dataset("dexforge/reach-apple-v0")
    assert ds.total_episodes == 3
    for ep in ds.iterate_episodes():
        assert bool(ep.infos["success"][-1]) and bool(ep.terminations[-1])
        assert ep.observations.shape[0] == ep.actions.shape[0] + 1
        assert ep.infos["state"].shape[0] == ep.observations.shape[0]
        from dexforge.sim.gym_env import observe

        for k in (0, len(ep.actions)):  # the recorded states restore the simulator (reset and final)
            r.sim.set_state(ep.infos["state"][k][None], ids=[0])
            np.testing.assert_allclose(observe(r.sim)[0], ep.observations[k], rtol=1e-5, atol=1e-5)
    assert ds.storage.metadata["dexforge_env_steps"] == res["env_steps"]


def test_cli_eval_json_and_bad_task(task_dir, tmp_path):
    from typer.testing import CliRunner

    from dexforge.cli import app

    runner = CliRunner()
    out = runner.invoke(app, ["train", str(task_dir), "--num-envs", "2", "--json"])
    assert out.exit_code == 0, out.output
    res = runner.invoke(app, ["eval", str(task_dir), "--episodes", "2", "--num-envs", "2", "--json"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout[res.stdout.index("{"):])
    assert data["episodes"] == 2 and len(data["per_stage"]) == 1 and 0.0 <= data["success_rate"] <= 1.0
    bad = runner.invoke(app, ["eval", str(tmp_path / "nowhere")])
    assert bad.exit_code != 0 and "task.yaml" in bad.output
