"""``dexforge bench sim --backend warp --json`` and ``--sim-backend`` selection, on Warp's CPU device."""

from __future__ import annotations

import json
import os

import pytest
from typer.testing import CliRunner

pytest.importorskip("mujoco_warp", reason="the warp extra is missing: pip install 'dexforge[warp]'")

from dexforge.cli import app  # noqa: E402

KEYS = {"model", "num_envs", "device", "dexforge_sps", "physics_sps", "first_step_s", "cpu_threads_sps",
        "ratio_cpu_threads", "load"}


def test_bench_sim_warp_json_rows_name_the_device():
    res = CliRunner().invoke(app, ["bench", "sim", "--backend", "warp", "--json", "--models", "adroit_door",
                                   "--num-envs", "2", "--warp-steps", "2", "--reps", "1"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout[res.stdout.index("{") :])
    assert "load" in out["machine"]
    rows = out["rows"]
    assert [r["num_envs"] for r in rows] == [2]
    for r in rows:
        assert set(r) == KEYS and r["model"] == "adroit_door" and r["device"] == "warp:cpu"
        assert r["dexforge_sps"] > 0 and r["physics_sps"] > 0 and r["cpu_threads_sps"] > 0 and r["first_step_s"] > 0
        assert abs(r["ratio_cpu_threads"] - r["dexforge_sps"] / r["cpu_threads_sps"]) < 1e-3
        assert r["load"] >= 0


def test_bench_sim_rejects_unknown_backend():
    res = CliRunner().invoke(app, ["bench", "sim", "--backend", "jax"])
    assert res.exit_code != 0
    assert "unknown backend 'jax'" in str(res.exception) + res.output


def test_sim_backend_option_selects_warp_for_every_batchsim(monkeypatch, tmp_path):
    from dexforge.sim.batch import BatchSim

    monkeypatch.setenv("DEXFORGE_SIM_BACKEND", "cpu")  # restored after the test
    res = CliRunner().invoke(app, ["eval", str(tmp_path / "missing_task"), "--sim-backend", "warp"])
    assert res.exit_code != 0  # no task there; the option itself parsed and took effect
    assert os.environ["DEXFORGE_SIM_BACKEND"] == "warp"
    sim = BatchSim.adroit_door(1)
    assert sim.backend == "warp" and sim.device == "warp:cpu"
    assert BatchSim.adroit_door(1, backend="cpu").device == "cpu-threads"
