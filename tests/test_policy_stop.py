"""A run keeps its budget or stops and says why: a stage whose pool succeeds nowhere raises
``StageFailedError`` naming the stage, the reason and what to try (metrics.json keeps the partial rows), and
the report's RL-share table reads the prior-alone / after-PPO rates."""

from __future__ import annotations

import json

import pytest

pytest.importorskip("ompl")


@pytest.fixture()
def far_task(tmp_path):
    from dexforge.scene.config import SceneConfig
    from dexforge.scene.io import save_scene

    # the apple sits 1.6 m in front of the arm's base: no plan reaches it
    cfg = SceneConfig(name="reach_far_apple", instruction="reach the apple", robot={"name": "franka_leap"},
                      objects=[{"name": "apple", "asset": "everyday/apple", "pos": [1.1, 0.0, 0.0]}],
                      stages=[{"name": "00_approach_apple", "instruction": "approach the apple",
                               "method": "motion_planning", "control_joint": "arm",
                               "target": {"object": "apple", "anchor": "top", "offset": [0, 0, 0.1],
                                          "approach": "top"},
                               "success": "palm within 0.03 m and 15 degrees of the pre-grasp pose at the apple"},
                              {"name": "01_grasp_apple", "instruction": "grasp the apple", "method": "RL",
                               "control_joint": "hand", "success": "at least three fingertips touch the apple"}],
                      randomization={"object_pos": 0.0, "object_yaw": 0.0, "robot_qpos": 0.0})
    d = tmp_path / "far"
    d.mkdir()
    save_scene(cfg, d / "task.yaml")
    return d


def test_stage_that_succeeds_nowhere_stops_the_run_and_says_why(far_task, capsys):
    from dexforge.recipes.gendexhand import StageFailedError, TaskRunner, TrainOptions

    r = TaskRunner(far_task, TrainOptions(num_envs=2, pool_episodes=2, progress=False, trial_run=False))
    with pytest.raises(StageFailedError) as exc:
        r.train()
    e = exc.value
    assert e.stage == "00_approach_apple" and "no executable plan in 2 start worlds" in e.reason
    assert "dexforge refine" in e.hint and "00_approach_apple" in str(e)
    m = json.loads((r.out / "metrics.json").read_text())["train"]
    assert m["stopped"]["stage"] == "00_approach_apple" and len(m["stages"]) == 1  # stage 2 never started
    assert not r.stage_dir(1).exists()
    err = capsys.readouterr().err  # progress lines on stderr whatever stdout is
    assert "stage 1/2 00_approach_apple" in err and "planning and executing" in err and "STOP" in err


def test_rl_share_says_which_did_the_work():
    from dexforge.recipes.gendexhand_train import rl_share

    rows = [{"stage": "a", "method": "RL", "prior_success_rate": 0.9, "pool_success_rate": 0.9, "pool_episodes": 10},
            {"stage": "b", "method": "RL", "prior_success_rate": 0.0, "pool_success_rate": 0.5, "pool_episodes": 10},
            {"stage": "c", "method": "RL", "prior_success_rate": 0.4, "pool_success_rate": 0.7, "pool_episodes": 10},
            {"stage": "d", "method": "motion_planning", "pool_success_rate": 1.0}]
    out = rl_share(rows)
    assert [(o["stage"], o["did the work"]) for o in out] == [("a", "prior"), ("b", "PPO"), ("c", "both")]
    assert [o["gain"] for o in out] == [0.0, 0.5, 0.3]


def test_run_passes_robot_to_generation_and_refuses_an_unknown_prior(tmp_path, monkeypatch):
    import dexforge.tasks.pipeline as pipeline
    from dexforge.errors import ConfigError
    from dexforge.recipes.gendexhand import PolicyError
    from dexforge.recipes.gendexhand_run import RunOptions, run_instruction

    seen = {}

    def fake_generate(opts):
        seen["robot"] = opts.robot
        return type("Summary", (), {"tasks": []})()

    monkeypatch.setattr(pipeline, "generate_tasks", fake_generate)
    with pytest.raises(PolicyError, match="task generation failed"):
        run_instruction(RunOptions(instruction="open the cabinet door", out=tmp_path / "run", robot="franka_leap"))
    assert seen["robot"] == "franka_leap"
    from dexforge.actions.stage import check_prior

    with pytest.raises(ConfigError, match="unknown prior 'magic'.*tuned, generic, none"):
        check_prior("magic")
    assert check_prior(True) == "tuned" and check_prior(False) == "none" and check_prior("generic") == "generic"
