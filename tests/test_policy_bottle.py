"""The bottle chain (plan to a stand-off, Cartesian final approach, thumb-first power grasp + residual, lift on
the shoulder joint + residual) at a tiny PPO budget succeeds from the primitive priors under the honest grasp
check (thumb + >= 2 fingers, object still, held 0.5 s)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("ompl")

_STAGES = [
    {"name": "00_approach_bottle", "instruction": "approach the bottle", "method": "motion_planning",
     "control_joint": "arm", "target": {"object": "bottle", "anchor": "center", "offset": [0.0, 0.0, 0.0],
                                        "approach": "side"},
     "success": "palm within 0.03 m and 15 degrees of the pre-grasp pose at the bottle"},
    {"name": "01_grasp_bottle", "instruction": "grasp the bottle", "method": "RL", "control_joint": "hand",
     "success": "at least three fingertips touch the bottle and it does not slip for 0.5 s"},
    {"name": "02_lift_bottle", "instruction": "lift the bottle", "method": "RL", "control_joint": "lift_inspire",
     "success": "the bottle is 0.10 m above its start while held"},
]


@pytest.fixture()
def bottle_task(tmp_path):
    from dexforge.scene.config import SceneConfig
    from dexforge.scene.io import save_scene

    # the scene `dexforge generate --instruction "pick up the bottle"` produces (heuristic backend, seed 0)
    cfg = SceneConfig(name="lift_bottle", instruction="Pick up the bottle from the table and hold it in the air.",
                      robot={"name": "ur10e_shadow", "base_pos": [-0.5, 0.0, 0.0]},
                      objects=[{"name": "bottle", "asset": "everyday/bottle", "pos": [0.0202, -0.2723, 0.0],
                                "quat": [0.12836696603295, 0.0, 0.0, -0.9917267375802145]}],
                      stages=_STAGES)
    d = tmp_path / "lift_bottle"
    d.mkdir()
    save_scene(cfg, d / "task.yaml")
    return d


def test_bottle_chain_succeeds_from_primitive_priors(bottle_task):
    import torch

    from dexforge.recipes.gendexhand import TaskRunner, TrainOptions

    torch.set_num_threads(1)
    r = TaskRunner(bottle_task, TrainOptions(timesteps=64, num_envs=2, pool_episodes=2, progress=False, trial_run=False))
    m = r.train()
    assert [s["pool_successes"] for s in m["stages"]] == [2, 2, 2], m["stages"]
    # the lifted bottle ends well above the table, held by the fingers
    assert r.sim.object_pos("bottle")[:, 2].min() > 0.09
    assert (r.sim.contact_forces("bottle")[:, 1:5] > 1.0).sum(-1).min() >= 2  # >= 2 fingers still squeezing
    # chains after other plans in the same process repeat it (OMPL re-seeded per plan; before, the second
    # chain planned other stand-off paths and lost the grasp: approach 2/2, grasp 0/2)
    for _ in range(2):
        ev = r.chain(2)
        assert [s["succeeded"] for s in ev["per_stage"]] == [2, 2, 2], ev["per_stage"]


def test_free_object_grasp_prior_closes_the_thumb_first(bottle_task):
    from dexforge.control import primitives as P
    from dexforge.recipes.gendexhand import TaskRunner, TrainOptions

    r = TaskRunner(bottle_task, TrainOptions(num_envs=1, progress=False, trial_run=False))
    g = r.primitive_for(1)
    assert isinstance(g, P.Grasp) and g.cfg.thumb_lead > 0 and "LFJ4" in g.cfg.still_joints
    r.sim.set_control_mode("hand", action_type="delta")
    g.reset(np.arange(1))
    q0 = g.start_q.copy()
    early = g.targets()
    moved = np.abs(early - q0)[0, g.hand] > 1e-9  # [H]
    assert moved[g.thumb].any() and not moved[~g.thumb].any()  # only the thumb moves in the first step
    lf4 = [i for i, j in enumerate(g.hand) if r.sim.layout.robot_joints[j].endswith("LFJ4")]
    assert np.allclose(g.closed[0, g.hand[lf4]], q0[0, g.hand[lf4]])  # no little-finger cupping
    # the thumb closes only thumb_closure / closure of the synergy's way (all the way pushed the bottle off the palm)
    full = P.closing_posture(r.sim, g.point_fn(r.sim), g.cfg.closure, g.cfg.still_joints)  # [1, J]
    th = g.hand[g.thumb]
    ratio = g.cfg.thumb_closure / g.cfg.closure
    assert 0.0 < ratio < 1.0 and g.cfg.close_steps >= 40
    assert np.allclose(g.closed[0, th] - q0[0, th], ratio * (full[0, th] - q0[0, th]))
    fingers = g.hand[~g.thumb]
    assert np.allclose(g.closed[0, fingers], full[0, fingers])


def test_freeze_dofs_approach_prior_reaches_the_grasp_pose(bottle_task):
    """The arm-only RL approach (``freeze_dofs``) with a zero residual is the planned approach: a collision-checked
    plan to the stand-off, then the palm line in (the straight palm line alone stalled 4.5-5 cm short, the wrist
    on the table, 0/8)."""
    import torch

    from dexforge.actions.approach import PlannedApproach
    from dexforge.learn.eval import rollout_stage
    from dexforge.recipes.gendexhand import TaskRunner, TrainOptions
    from dexforge.rewards.codegen import load_stage_functions

    torch.set_num_threads(1)
    r = TaskRunner(bottle_task, TrainOptions(mode="freeze_dofs", num_envs=2, progress=False, trial_run=False))
    assert r.stages[0].method == "RL" and r.stages[0].control_mode == "arm"
    pool = r._reset_pool(2)
    env = r.stage_env(0, pool, load_stage_functions(r.generate_code(0, None)))
    assert isinstance(env.prior, PlannedApproach)
    ro = rollout_stage(env, pool, policy=lambda obs: np.zeros((2, env.action_dim)))
    assert ro.success.all(), ro.lengths
    assert ro.lengths.max() < 200  # within the stage's episode
