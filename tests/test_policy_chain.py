"""The cabinet-door chain (plan to a stand-off, final approach, grasp synergy + residual, arc + residual) at
a tiny PPO budget succeeds from the primitive priors; the no_subgoal mode builds a whole-task schedule."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("ompl")

_STAGES = [
    {"name": "00_approach_cabinet", "instruction": "approach the cabinet door handle", "method": "motion_planning",
     "control_joint": "arm",
     "target": {"object": "cabinet", "handle": "door_hinge", "offset": [-0.067, -0.044, 0.0], "approach": "front"},
     "success": "palm within 0.03 m of the pre-grasp pose 0.08 m in front of the cabinet handle"},
    {"name": "01_grasp_cabinet", "instruction": "grasp the door handle", "method": "RL", "control_joint": "hand",
     "success": "at least three fingertips touch the cabinet handle and it does not slip for 0.5 s"},
    {"name": "02_open_cabinet", "instruction": "open the cabinet door", "method": "RL", "control_joint": "both",
     "success": "door_hinge of the cabinet is at least 60% open"},
]


def _cabinet(tmp_path, randomization=None):
    from dexforge.scene.config import SceneConfig
    from dexforge.scene.io import save_scene

    # the scene `dexforge generate --instruction "open the cabinet door"` produces (heuristic backend, seed 0)
    cfg = SceneConfig(name="open_cabinet_door", instruction="Open the door of the cabinet.",
                      robot={"name": "ur10e_shadow", "base_pos": [-0.5, 0.0, 0.0]},
                      objects=[{"name": "cabinet", "asset": "articulated/cabinet", "pos": [0.0772, -0.4661, 0.0],
                                "quat": [0.9428702722538304, 0.0, 0.0, -0.33316009619999165]}],
                      stages=_STAGES, randomization=randomization or {})
    d = tmp_path / "open_cabinet_door"
    d.mkdir()
    save_scene(cfg, d / "task.yaml")
    return d


@pytest.fixture()
def cabinet_task(tmp_path):
    return _cabinet(tmp_path, {"object_pos": 0.0, "object_yaw": 0.0, "robot_qpos": 0.0})


def test_cabinet_chain_succeeds_from_primitive_priors(cabinet_task):
    import torch

    from dexforge.recipes.gendexhand import TaskRunner, TrainOptions

    torch.set_num_threads(1)
    r = TaskRunner(cabinet_task, TrainOptions(timesteps=64, num_envs=2, pool_episodes=2, progress=False, trial_run=False))
    assert r.sim.control.action_type == "delta"
    m = r.train()
    assert [s["pool_successes"] for s in m["stages"]] == [2, 2, 2], m["stages"]
    # the approach stage's success target is the grasp pose (fingers around the handle), reached by the plan
    ev = r.evaluate(2)
    assert ev["success_rate"] > 0, ev
    assert [s["method"] for s in ev["per_stage"]] == ["motion_planning", "RL", "RL"]
    door = r.sim.joint_qpos("cabinet", "door_hinge")
    assert door.max() > 0.5 * 2.0  # the last chained episode left the door well open


def test_no_subgoal_prior_is_a_schedule_of_stage_primitives(cabinet_task):
    from dexforge.control import primitives as P
    from dexforge.recipes.gendexhand import TaskRunner, TrainOptions

    r = TaskRunner(cabinet_task, TrainOptions(mode="no_subgoal", num_envs=1, progress=False, trial_run=False))
    prior = r.primitive_for(0)
    assert isinstance(prior, P.Sequence)
    names = [type(p).__name__ for p in prior.parts]
    assert names[0].endswith("Approach") and names[1:] == ["Grasp", "Articulate"], names
    assert prior.bounds[-1] <= r.stages[0].episode_steps
    r.sim.set_control_mode("both", action_type="delta")
    prior.reset(np.arange(1))
    start = r.sim.palm_pos.copy()
    for _ in range(int(prior.bounds[0])):
        r.sim.set_joint_targets(prior.targets())
        r.sim.step()
    assert np.linalg.norm(r.sim.palm_pos - start) > 0.05  # the approach part moved the palm toward the handle


def test_randomized_worlds_reuse_one_plan_and_zero_residual_is_the_prior(tmp_path):
    """Every world differs (object pose, arm joints): the approach is planned once and shifted onto the other
    worlds (collision-checked), the chain still succeeds; ``zero_residual`` runs the priors alone."""
    import torch

    from dexforge.recipes.gendexhand import TaskRunner, TrainOptions

    torch.set_num_threads(1)
    task = _cabinet(tmp_path, {"object_pos": 0.015, "object_yaw": 0.15, "robot_qpos": 0.01})
    r = TaskRunner(task, TrainOptions(timesteps=64, num_envs=3, pool_episodes=3, progress=False, trial_run=False))
    pool = r._reset_pool(3)
    assert len({np.round(row, 4).tobytes() for row in pool}) == 3  # distinct worlds
    m = r.train()
    assert m["stages"][0]["pool_successes"] == 3, m["stages"]
    ev = r.chain(3, zero_residual=True, reset_offset=123)
    stats = r.plan_stats()
    assert stats and all(k.startswith("00_approach_cabinet/") for k in stats), stats
    for seg in stats.values():  # every segment of the approach: planned once, shifted onto the other worlds
        assert seg["planned"] == 1 and seg["reused"] == 5 and seg["rejected"] == 0, stats
    assert ev["per_stage"][0]["succeeded"] == 3 and ev["success_rate"] > 0, ev
