"""``dexforge bench sim --json`` end to end on a tiny budget."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from dexforge.cli import app

KEYS = {"model", "num_envs", "threads", "dexforge_sps", "rollout_sps", "gymnasium_sps", "ratio_rollout", "ratio_gymnasium"}


def test_bench_sim_json_rows():
    res = CliRunner().invoke(
        app,
        ["bench", "sim", "--json", "--models", "adroit_door", "--num-envs", "1,4", "--reps", "1", "--worlds-steps", "8"],
    )
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout[res.stdout.index("{") :])
    rows = out["rows"]
    assert [r["num_envs"] for r in rows] == [1, 4]
    for r in rows:
        assert set(r) == KEYS and r["model"] == "adroit_door" and r["threads"] == 2
        assert r["dexforge_sps"] > 0 and r["rollout_sps"] > 0 and r["gymnasium_sps"] > 0
        assert abs(r["ratio_rollout"] - r["dexforge_sps"] / r["rollout_sps"]) < 1e-2
        assert abs(r["ratio_gymnasium"] - r["dexforge_sps"] / r["gymnasium_sps"]) < 1e-2


def test_bench_sim_rejects_unknown_model():
    res = CliRunner().invoke(app, ["bench", "sim", "--models", "nope"])
    assert res.exit_code != 0
    assert "unknown benchmark model" in str(res.exception) + res.output
