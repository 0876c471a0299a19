"""``dexforge codex grasp`` end to end (tiny budget)."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from dexforge.cli import app

runner = CliRunner()


def test_codex_grasp_json_and_renders(tmp_path):
    res = runner.invoke(app, ["codex", "grasp", "--object", "functional/hot_glue_gun", "--num", "1", "--seed", "1",
                              "--json", "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    assert data["object"] == "functional/hot_glue_gun"
    (g,) = data["grasps"]
    assert set(g) >= {"feasible", "metric", "activation_distance", "activation_angle", "seconds"}
    assert g["feasible"] is True and g["metric"] > 0 and g["activation_distance"] <= 0.01
    png = tmp_path / "grasp_0.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    saved = json.loads((tmp_path / "grasps.json").read_text())
    assert len(saved["grasps"][0]["q"]) == 23 and saved["renders"] == ["grasp_0.png"]


def test_codex_grasp_rejects_bad_input():
    res = runner.invoke(app, ["codex", "grasp", "--object", "functional/air_duster", "--p-act", "1,2"])
    assert res.exit_code == 1 and "--p-act" in res.output
    res = runner.invoke(app, ["codex", "grasp", "--object", "functional/air_duster", "--algorithm", "XX"])
    assert res.exit_code == 1 and "--algorithm" in res.output
