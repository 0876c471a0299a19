"""From-scratch Δ-pose tasks (every registered one): contract, named terms, success tests, Δ-pose motion,
determinism; the joint-delta bench stage; and ``dexforge bench ppo`` rows on a tiny budget."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from dexforge.learn.scratch import SCRATCH_TASKS, load_tasks, make_task

load_tasks()


@pytest.mark.parametrize("name", SCRATCH_TASKS.names())
def test_task_builds_steps_and_logs_named_terms(name):
    from dexforge.learn.vec_task import VecTask, check_step_output

    task = make_task(name, num_envs=4, nthread=1)
    assert isinstance(task, VecTask)
    obs = task.reset()
    assert obs.shape == (4, task.num_obs) and obs.dtype == torch.float32
    g = torch.Generator().manual_seed(0)
    for _ in range(5):
        out = task.step(torch.rand((4, task.num_actions), generator=g) * 2 - 1)
        check_step_output(task, out)
    terms = out[3]["terms"]
    assert set(terms) == set(task.weights), "every weighted term is computed and logged under its name"
    assert all(torch.isfinite(v).all() for v in terms.values())
    assert SCRATCH_TASKS.get(name).budget > 0


@pytest.mark.parametrize("name", SCRATCH_TASKS.names())
def test_same_seed_same_trajectory(name):
    a, b = make_task(name, num_envs=2, nthread=1, seed=5), make_task(name, num_envs=2, nthread=1, seed=5)
    oa, ob = a.reset(), b.reset()
    act = torch.full((2, a.num_actions), 0.5)
    for _ in range(3):
        oa, *_ = a.step(act)
        ob, *_ = b.step(act)
    torch.testing.assert_close(oa, ob)


def test_delta_pose_action_moves_the_ee_and_stays_in_the_workspace():
    task = make_task("reach", num_envs=2, nthread=1)
    task.reset()
    x0 = task.ee_pos[:, 0].clone()
    for _ in range(6):
        task.step(torch.tensor([[1.0, 0.0, 0.0]] * 2))
    assert (task.ee_pos[:, 0] > x0 + 0.05).all(), "+x action moves the EE forward"
    for _ in range(40):  # push down past the workspace floor
        task.step(torch.tensor([[0.0, 0.0, -1.0]] * 2))
    assert (task.tpos[:, 2] >= task.cfg.workspace_lo[2] - 1e-12).all()
    assert (task.ee_pos[:, 2] > task.cfg.workspace_lo[2] - 0.02).all()


def test_reach_success_at_the_goal_only():
    task = make_task("reach", num_envs=3, nthread=1)
    task.reset()
    task.goal[:] = task.ee_pos.double()
    task.goal[1, 2] += 0.05  # 5 cm away: not reached
    assert task.success().tolist() == [True, False, True]
    _, rew, dones, extras = task.step(torch.zeros(3, 3))
    assert extras["success"][0] and dones[0] and not extras["time_outs"][0]


def test_push_success_test():
    push = make_task("push", num_envs=2, nthread=1)
    push.reset()
    c = push.cube()[:, :2].clone()
    push.goal[0] = c[0]
    push.goal[1] = c[1] + torch.tensor([0.1, 0.0], dtype=torch.float64)
    assert push.success().tolist() == [True, False]


@pytest.fixture(scope="module")
def lift():
    """One lift task for the tests below (each resets it; instance patches go through ``monkeypatch``)."""
    return make_task("lift", num_envs=4, nthread=1)


def test_lift_success_needs_the_hold_and_a_drop_restarts_it(lift, monkeypatch):
    lift.reset()
    assert not lift.success().any(), "a cube resting on the table is not lifted"
    k = lift.cfg.hold_steps
    h = torch.tensor([0.06, 0.04, 0.06, 0.06], dtype=torch.float64)  # [N] cube bottom heights (lift_height 0.05)
    monkeypatch.setattr(lift, "height", lambda: h)
    for i in range(k):
        assert not lift.success().any(), f"not yet held after {i} steps"
        lift.update_task()
    assert lift.success().tolist() == [True, False, True, True]
    h[2] = 0.0  # world 2 drops the cube
    lift.update_task()
    assert lift.success().tolist() == [True, False, False, True] and lift.held.tolist() == [k + 1, 0, 0, k + 1]


def test_lift_terms_on_the_reset_state(lift):
    from dexforge.learn.scratch.lift import REACH_SCALE

    lift.reset()
    act = torch.tensor([[0.0, 0.0, 0.0, 1.0], [0.5, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0, -1.0], [0.0, 0.0, 0.0, 1.0]])
    _, _, _, extras = lift.step(act)
    t = extras["terms"]
    assert t["grasp"].tolist() == [0.0] * 4 and t["lifted"].tolist() == [0.0] * 4 and t["height"].tolist() == [0] * 4
    d = torch.linalg.norm(lift.grasp_point() - lift.cube(), dim=-1)
    torch.testing.assert_close(t["reach"], (1.0 - torch.tanh(d / REACH_SCALE)).float())
    torch.testing.assert_close(t["action"], torch.tensor([0.0, 0.25, 0.0, 0.0]), msg="the gripper entry is free")


def test_binary_gripper_and_episodes_that_outlast_success(lift, monkeypatch):
    lift.reset()
    lo, hi = lift.grip_range[0]
    lift.step(torch.tensor([[0.0, 0.0, 0.0, 0.2], [0.0, 0.0, 0.0, -0.2]] * 2))
    assert lift.sim.robot_qpos_target[:, lift.grip[0]].tolist() == [hi, lo] * 2, "sign of the entry: open / closed"
    monkeypatch.setattr(lift, "max_episode_length", 3)
    monkeypatch.setattr(lift, "success", lambda: torch.tensor([True, False, True, False]))
    out = [lift.step(torch.zeros(4, 4)) for _ in range(2)]
    assert not out[0][2].any(), "success does not end a lift episode"
    dones, extras = out[1][2], out[1][3]
    assert dones.all() and extras["success"].tolist() == [True, False, True, False]
    assert extras["time_outs"].all()


def test_scripted_top_down_grasp_lifts_the_cube(lift):
    """The task is solvable with its actions: descend, close, wait for the fingers, lift, hold."""
    lift.reset()
    c0 = lift.cube().clone()  # [N, 3]
    ok = torch.zeros(4, dtype=torch.bool)
    for k in range(lift.max_episode_length):
        tgt = c0.clone()
        tgt[:, 2] = 0.15 if k >= 17 else 0.0
        a = ((tgt - lift.ee_pos) / lift.cfg.pos_scale).clamp(-1, 1)
        grip = torch.full((4, 1), 1.0 if k < 4 else -1.0, dtype=torch.float64)
        _, _, dones, extras = lift.step(torch.cat([a, grip], -1).float())
        ok |= dones & extras["success"]
    assert ok.all(), "every world lifts and holds the cube"


def test_unknown_task_and_field_are_named():
    from dexforge.errors import ConfigError

    with pytest.raises(ConfigError, match="did you mean 'push'"):
        make_task("psh")
    with pytest.raises(ConfigError, match="num_worlds"):
        make_task("reach", num_worlds=3)


def test_joint_delta_stage_task_and_random_rate():
    from dexforge.learn.bench import make_stage_task, sim_rate
    from dexforge.learn.vec_task import check_step_output

    task = make_stage_task("joint_delta", 4, sim_threads=1)
    task.reset()
    out = task.step(torch.zeros(4, task.num_actions))
    check_step_output(task, out)
    assert set(out[3]["terms"]) == {"reach", "action"}
    assert sim_rate(task, 16) > 0


def test_bench_ppo_cli_rows(tmp_path):
    from typer.testing import CliRunner

    from dexforge.cli import app

    res = CliRunner().invoke(app, ["bench", "ppo", "--json", "--num-envs", "4", "--tasks", "none", "--no-sb3",
                                   "--sim-threads", "1"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout[res.stdout.index("{"):])
    rows = out["rows"]
    assert [(r["stage"], r["num_envs"]) for r in rows] == [("joint_delta", 4), ("delta_pose", 4)]
    for r in rows:
        assert r["train_sps"] > 0 and r["sim_sps"] > 0
        tr, sim = np.array(r["train_windows_sps"]), np.array(r["sim_windows_sps"])
        assert len(tr) == len(sim) == r["iterations"] == 7  # 8 iterations, the first a warm-up
        assert np.isclose(r["ratio"], np.median(tr / sim), rtol=1e-2)  # paired: each iteration / its window
        assert np.isclose(r["train_sps"], np.median(tr), rtol=1e-2) and set(r["update_threads"]) <= {1, 2}
        assert 0.0 < r["ratio_own_actions"] < 1.0  # the iteration also acts and updates outside task.step
        assert r["sim_own_sps"] > r["train_sps"]
    bad = CliRunner().invoke(app, ["bench", "ppo", "--tasks", "rech"])
    assert bad.exit_code != 0 and "rech" in (bad.output + str(bad.exception))


def test_bench_resume_evaluates_kept_runs_instead_of_retraining(tmp_path):
    pytest.importorskip("stable_baselines3")
    from dexforge.learn.bench import PPOBenchConfig, scratch_rows

    cfg = PPOBenchConfig(budgets={"reach": 64}, scratch_envs=4, eval_envs=4, sim_threads=1, work=str(tmp_path),
                         resume=True)
    first = scratch_rows("reach", cfg, tmp_path)
    again = scratch_rows("reach", cfg, tmp_path)
    assert [r["trainer"] for r in first] == ["dexforge", "sb3"] and not first[1]["reused"]
    assert again[0]["resumed_steps"] == again[0]["env_steps"] == 64, "the finished dexforge run is not retrained"
    assert again[1]["reused"] and again[1]["train_seconds"] == first[1]["train_seconds"]
    assert [r["success_rate"] for r in again] == [r["success_rate"] for r in first]
    assert all(r["num_envs"] == 4 for r in first)
    kept = json.loads((tmp_path / "sb3_reach" / "sb3.json").read_text())
    assert kept["budget"] == 64 and kept["env_steps"] == again[1]["env_steps"] and kept["seed"] == cfg.seed
