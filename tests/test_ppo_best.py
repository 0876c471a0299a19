"""Rolling a collapsed PPO run back (``PPOConfig.keep_best``): the windowed training success picks the best
iterate, a new high writes its checkpoint, the run uses it only when the final window fell by ``rollback_drop``,
``load_policy(best=True)`` follows that decision, a fresh run drops a stale best."""

from __future__ import annotations

import json

import pytest
import torch


def _row(steps, eps, rate):
    return {"env_steps": float(steps), "rollout/episodes": float(eps), "rollout/success_rate": rate}


def test_window_picks_the_earliest_iterate_of_each_new_high(tmp_path):
    from dexforge.learn.best_iterate import BestIterate

    saved = []
    b = BestIterate(True, 2, 0.2, tmp_path / "best.pt", [])
    rows = [_row(100, 4, 1.0),   # 4 episodes: under the 8-episode minimum, no pick
            _row(200, 4, 0.5),   # window 8 episodes at 0.75: the first high
            _row(300, 10, 0.5),  # 14 episodes, (2 + 5) / 14 = 0.5: lower
            _row(400, 10, 0.9),  # (5 + 9) / 20 = 0.7: below 0.75
            _row(500, 10, 0.9),  # 0.9: new high
            _row(600, 10, 0.9),  # 0.9 again: not a new high (the earliest iterate is kept)
            _row(700, 0, 0.0)]   # no finished episode: the window keeps the last one's 0.9
    for r in rows:
        b.update(r, saved.append)
    assert saved == [tmp_path / "best.pt"] * 2
    assert b.summary() == {"env_steps": 500.0, "success_rate": 0.9, "final_success_rate": 0.9, "window": 2,
                           "use_best": False}  # no fall: the last iterate stays the policy
    # a resumed run replays the history: same high, nothing written
    again, written = BestIterate(True, 2, 0.2, tmp_path / "best.pt", rows), []
    again.update(_row(800, 10, 0.9), written.append)
    assert again.summary()["env_steps"] == 500.0 and written == []
    # a collapse: the final window falls from 0.9 to 0.35 -> rolled back; to 0.75 -> not (under the 0.2 drop)
    for (a, b), use in (((0.0, 0.7), True), ((0.6, 0.9), False)):
        c = BestIterate(True, 2, 0.2, tmp_path / "best.pt", rows)
        c.update(_row(800, 10, a), None)
        c.update(_row(900, 10, b), None)
        s = c.summary()
        assert s["use_best"] is use and s["env_steps"] == 500.0, s
    assert c.summary()["final_success_rate"] == 0.75
    # the most recent episodes are counted back until 8 have finished (long failing episodes end rarely)
    c = BestIterate(True, 2, 0.2, tmp_path / "best.pt", rows)
    for k in range(3):
        c.update(_row(800 + 100 * k, 3, 0.0), None)
    assert c.final_rate() == 0.0 and c.summary()["use_best"] is True  # 3 iterations: 9 episodes, none a success
    few = BestIterate(True, 2, 0.2, tmp_path / "best.pt", [_row(100, 10, 1.0), _row(200, 1, 0.0)])
    assert few.final_rate() == pytest.approx(10 / 11)
    # before every world has run a whole episode only quick successes have ended: those iterations do not count
    late = BestIterate(True, 2, 0.2, tmp_path / "best.pt", [_row(100, 10, 1.0)] + rows[2:], start_env_steps=250)
    assert late.summary()["env_steps"] == 500.0 and late.rows[0] == (5.0, 10.0)
    # a run that never succeeded has nothing to roll back to
    zero = BestIterate(True, 2, 0.2, tmp_path / "z", [_row(100, 10, 0.0), _row(200, 10, 0.0)])
    assert zero.summary()["use_best"] is False
    assert BestIterate(False, 2, 0.2, tmp_path / "x", rows).summary() is None  # off


def test_train_keeps_the_best_iterate_and_load_policy_uses_it(tmp_path):
    pytest.importorskip("rsl_rl")
    from tests.test_ppo_vec import PointReach, _cfg

    from dexforge.learn.ppo import load_policy, train

    torch.set_num_threads(1)
    cfg = _cfg(keep_best=True, best_window=2)
    res = train(PointReach(n=32, seed=0), cfg, tmp_path, total_env_steps=32 * 10 * 12, seed=0, progress=False)
    meta = json.loads((tmp_path / "training.json").read_text())
    assert res.best is not None and meta["best"] == res.best
    assert 0 < res.best["env_steps"] <= res.env_steps and (tmp_path / "best_checkpoint.pt").is_file()
    hist = {int(h["env_steps"]): h for h in meta["history"]}
    assert int(res.best["env_steps"]) in hist  # the iterate of a logged iteration
    best_sd = torch.load(tmp_path / "best_checkpoint.pt", weights_only=False)["alg"]["actor_state_dict"]
    last_sd = torch.load(tmp_path / "checkpoint.pt", weights_only=False)["alg"]["actor_state_dict"]
    obs = torch.randn(5, 4)
    b, last = load_policy(tmp_path, best=True)(obs), load_policy(tmp_path)(obs)
    same = all(torch.equal(best_sd[k], last_sd[k]) for k in best_sd)
    assert torch.equal(b, last) == (same or not res.best["use_best"])  # best=True follows use_best
    # force the rollback decision: best=True now loads the best file
    meta["best"]["use_best"] = True
    (tmp_path / "training.json").write_text(json.dumps(meta))
    assert torch.equal(load_policy(tmp_path, best=True)(obs), _policy_from(best_sd, tmp_path, obs))
    # a fresh run in the same directory that never has 8 finished episodes leaves no stale best behind
    train(PointReach(n=2, seed=1), cfg, tmp_path, total_env_steps=2 * 10, seed=0, progress=False)
    assert not (tmp_path / "best_checkpoint.pt").exists()
    assert json.loads((tmp_path / "training.json").read_text())["best"] is None


def _policy_from(actor_sd, run_dir, obs):
    """The deterministic actions of ``actor_sd`` loaded through ``load_policy`` (a copy of the run's checkpoint)."""
    import shutil

    from dexforge.learn.ppo import load_policy

    d = run_dir.parent / "copy"
    d.mkdir(exist_ok=True)
    state = torch.load(run_dir / "checkpoint.pt", weights_only=False)
    state["alg"]["actor_state_dict"] = actor_sd
    torch.save(state, d / "checkpoint.pt")
    out = load_policy(d)(obs)
    shutil.rmtree(d)
    return out
