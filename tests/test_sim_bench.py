"""``dexforge bench sim --json`` end to end on a tiny budget."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from dexforge.cli import app

KEYS = {"model", "num_envs", "device", "threads", "dexforge_sps", "rollout_sps", "gymnasium_sps", "ratio_rollout", "ratio_gymnasium"}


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
        assert set(r) == KEYS and r["model"] == "adroit_door" and r["threads"] == 2 and r["device"] == "cpu-threads"
        assert r["dexforge_sps"] > 0 and r["rollout_sps"] > 0 and r["gymnasium_sps"] > 0
        assert abs(r["ratio_rollout"] - r["dexforge_sps"] / r["rollout_sps"]) < 1e-2
        assert abs(r["ratio_gymnasium"] - r["dexforge_sps"] / r["gymnasium_sps"]) < 1e-2


def test_bench_sim_rejects_unknown_model():
    res = CliRunner().invoke(app, ["bench", "sim", "--models", "nope"])
    assert res.exit_code != 0
    assert "unknown benchmark model" in str(res.exception) + res.output


def test_batched_api_reproduces_raw_rollout_bit_for_bit():
    import mujoco
    import mujoco.rollout
    import numpy as np

    from dexforge.sim.bench import _make_sim, _raw_model, _same_controls

    sim = _make_sim("adroit_door", 2, 2)
    actions = np.random.default_rng(0).uniform(-1, 1, (5, 2, sim.action_dim))
    model, state0 = _raw_model(sim)
    ctrl = _same_controls(sim, model, actions)
    sim.reset()
    for a in actions:
        sim.step(a)
    start = np.ascontiguousarray(np.broadcast_to(state0, (2, state0.size)))
    datas = [mujoco.MjData(model) for _ in range(2)]
    with mujoco.rollout.Rollout(nthread=2) as roll:
        out, _ = roll.rollout(model, datas, start, ctrl)
    qpos = out[:, -1, 1 : 1 + model.nq]  # FULLPHYSICS state: time, qpos, ...
    assert np.array_equal(qpos, sim.batch.bind("qpos"))
