"""``dexforge iker run`` end to end on a tiny budget, and ``dexforge scene import``."""

from __future__ import annotations

import json

import numpy as np
from typer.testing import CliRunner

from dexforge.cli import app
from dexforge.recipes.iker_scenarios import SCENARIOS
from dexforge.scene.io import save_scene


def test_iker_run_writes_metrics_program_and_report(tmp_path):
    scene = SCENARIOS["book_push"].config(1)
    save_scene(scene, tmp_path / "scene.yaml")
    out = tmp_path / "run"
    r = CliRunner().invoke(app, ["iker", "run", "push the red book to the edge of the table", "--scene",
                                 str(tmp_path / "scene.yaml"), "--out", str(out), "--train-steps", "128",
                                 "--num-envs", "4", "--eval-envs", "2", "--max-stages", "1", "--json"])
    assert r.exit_code == 0, r.output
    m = json.loads((out / "metrics.json").read_text())
    assert set(m) >= {"success_rate", "episodes", "stages", "done"}
    assert len(m["episodes"]) == 2
    ep = m["episodes"][0]
    assert set(ep) == {"success", "mean_keypoint_distance", "final_object_poses"}
    assert len(ep["final_object_poses"]["red_book"]) == 7 and ep["mean_keypoint_distance"] > 0
    assert m["success_rate"] == np.mean([e["success"] for e in m["episodes"]])
    st = m["stages"][0]
    assert st["object"] == "red_book" and st["grasp"] is False and st["env_steps"] >= 128
    code = (out / "stage_1" / "program.py").read_text()
    assert "def get_interaction_data" in code and "grasp_mode = False" in code
    assert (out / "stage_1" / "overlay.png").stat().st_size > 1000
    assert (out / "report.html").is_file() and (out / "transcript.jsonl").is_file()


def test_iker_run_rejects_unknown_robot_and_mode(tmp_path):
    save_scene(SCENARIOS["book_push"].config(1), tmp_path / "s.yaml")
    base = ["iker", "run", "push the red book to the edge of the table", "--scene", str(tmp_path / "s.yaml"),
            "--out", str(tmp_path / "o")]
    r = CliRunner().invoke(app, [*base, "--robot", "r2d2"])
    assert r.exit_code == 1 and "r2d2" in r.output
    r = CliRunner().invoke(app, [*base, "--mode", "voxels"])
    assert r.exit_code == 1 and "keypoint or pose" in r.output


def test_scene_import_cli(tmp_path):
    import trimesh

    trimesh.creation.box(extents=[0.1, 0.1, 0.1]).export(tmp_path / "cube.obj")
    T = np.eye(4)
    T[:3, 3] = [0.1, 0.0, 0.05]
    (tmp_path / "items.json").write_text(json.dumps([{"name": "cube", "mesh": "cube.obj",
                                                      "T_world_object": T.tolist(), "static": True}]))
    r = CliRunner().invoke(app, ["scene", "import", str(tmp_path / "items.json"), "--out",
                                 str(tmp_path / "scene.yaml"), "--json"])
    assert r.exit_code == 0, r.output
    from dexforge.scene import load_scene

    cfg = load_scene(json.loads(r.output)["scene"])
    assert cfg.objects[0].fixed and np.allclose(cfg.objects[0].pos, [0.1, 0.0, 0.0])
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps([{"name": "cube", "mesh": "cube.obj"}]))
    r = CliRunner().invoke(app, ["scene", "import", str(bad), "--out", str(tmp_path / "x.yaml")])
    assert r.exit_code == 1 and "[0].T_world_object" in r.output


def test_bench_budget_per_row():
    from dexforge.recipes.iker_bench import BenchConfig

    cfg = BenchConfig()
    assert cfg.steps("shoe_push/keypoint") == cfg.train_steps == 60_000  # not listed: the default
    assert cfg.steps("book_push/pose") == 30_000 and cfg.steps("book_push/keypoint") == 100_000
    assert cfg.steps("chain") == 40_000 and cfg.chain_rounds == 5
    full = BenchConfig(train_steps=150_000, budget={})  # what --full builds
    assert {full.steps(r) for r in ("shoe_place/keypoint", "chain", "book_reorient/pose")} == {150_000}
