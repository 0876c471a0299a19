"""``dexforge codex run`` end to end on a tiny budget (held-out phrasing), and refusal of unsupported tasks."""

from __future__ import annotations

import json

import numpy as np
from typer.testing import CliRunner

from dexforge.cli import app


def test_codex_run_json_and_run_directory(tmp_path):
    out = tmp_path / "run"
    res = CliRunner().invoke(app, ["codex", "run", "light up the plush sloth", "--out", str(out), "--candidates",
                                   "1", "--pool", "1", "--trials", "2", "--rl-episodes", "0", "--no-video", "--json"])
    assert res.exit_code == 0, res.output
    rates = json.loads(res.stdout)
    assert set(rates) == {"stable", "moved", "actuated", "holistic", "episodes"}
    assert rates["episodes"] == 2
    for k in ("stable", "moved", "actuated", "holistic"):
        assert rates[k] * 2 == round(rates[k] * 2)  # a fraction of the 2 episodes
    assert rates["holistic"] <= min(rates["stable"], rates["moved"], rates["actuated"])
    m = json.loads((out / "metrics.json").read_text())
    assert m["task"] == "illuminate_toy" and m["tool"] == "functional/flashlight"
    assert m["grounding"]["activation_mm"] < 3.0
    assert len(m["initial"]["per_candidate"]) == 1 and m["initial"]["per_candidate"][0]["trials"] == 2
    assert len(list(out.glob("cem_round*.png"))) == 6  # 6 VLM-CEM rounds rendered
    assert (out / "report.html").is_file() and (out / "config.yaml").is_file()
    goal = json.loads((out / "goal.json").read_text())
    assert len(goal["rounds"]) == 6 and all(len(r) == 10 for r in goal["rounds"])
    assert np.isclose(np.linalg.norm(goal["quat"]), 1.0)
    assert (out / "transcript.jsonl").stat().st_size > 0


def test_codex_run_refuses_an_unsupported_task(tmp_path):
    res = CliRunner().invoke(app, ["codex", "run", "open the cabinet door", "--out", str(tmp_path / "x"),
                                   "--rl-episodes", "0", "--json"])
    assert res.exit_code == 1
    assert "no library tool fits" in res.output


def test_codex_validation_keeps_the_prior_where_it_validates_better(tmp_path):
    from dexforge.recipes.codex import CodexConfig, run_codex

    cfg = CodexConfig(candidates=1, pool=1, trials=2, rl_episodes=2, rl_num_envs=2, video=False)
    m = run_codex("spritz some water on the whiteboard", tmp_path / "run", cfg=cfg, log=lambda *_: None)
    v = m["validation"]
    assert len(v["prior"]) == len(v["ppo"]) == len(v["learned_kept"]) == len(m["grasps"])
    assert v["learned_kept"] == [p >= q for p, q in zip(v["ppo"], v["prior"], strict=True)]
    for c, kept in enumerate(v["learned_kept"]):
        src = m["ppo"] if kept else m["initial"]  # the same worlds, the same actions: the same outcome
        assert m["codex"]["per_candidate"][c] == src["per_candidate"][c]
    assert m["policy"] == "ppo" and m["rl"]["episodes"] >= 2
    assert {m[k] for k in ("stable", "moved", "actuated", "holistic")} <= {0.0, 0.25, 0.5, 0.75, 1.0}
