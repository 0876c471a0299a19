"""The apple-in-bowl chain (plan to a stand-off above the apple, Cartesian final approach, top power grasp +
residual, planned carry over the bowl holding + squeezing the grasp's targets at a slow arm speed, release)
at a tiny PPO budget succeeds from the primitive priors, and the apple really is carried and ends in the bowl."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("ompl")

_STAGES = [
    {"name": "00_approach_apple", "instruction": "approach the apple", "method": "motion_planning",
     "control_joint": "arm",
     "target": {"object": "apple", "anchor": "top", "offset": [0.0, 0.0, 0.1], "approach": "top"},
     "success": "palm within 0.03 m and 15 degrees of the pre-grasp pose at the apple"},
    {"name": "01_grasp_apple", "instruction": "grasp the apple", "method": "RL", "control_joint": "hand",
     "success": "at least three fingertips touch the apple and it does not slip for 0.5 s"},
    {"name": "02_move_apple", "instruction": "move the apple above the bowl", "method": "motion_planning",
     "control_joint": "arm",
     "target": {"object": "bowl", "anchor": "top", "offset": [0.0, 0.0, 0.12], "approach": "top"},
     "success": "the apple is held within 0.04 m (horizontally) above the bowl"},
    {"name": "03_release_apple", "instruction": "release the apple into the bowl", "method": "RL",
     "control_joint": "hand", "success": "the apple rests in/on the bowl and no fingertip touches it"},
]


@pytest.fixture()
def apple_task(tmp_path):
    from dexforge.scene.config import SceneConfig
    from dexforge.scene.io import save_scene

    # the scene `dexforge generate --instruction "put the apple in the bowl"` produces (heuristic backend)
    cfg = SceneConfig(name="put_apple_in_bowl", instruction="Put the apple into the bowl.",
                      robot={"name": "ur10e_shadow", "base_pos": [-0.5, 0.0, 0.0]},
                      objects=[{"name": "apple", "asset": "everyday/apple", "pos": [-0.2, -0.3006, 0.0],
                                "quat": [0.8389840400228956, 0.0, 0.0, -0.5441560259584197]},
                               {"name": "bowl", "asset": "everyday/bowl", "pos": [0.0202, -0.2723, 0.0],
                                "quat": [0.12836696603295, 0.0, 0.0, -0.9917267375802145]}],
                      stages=_STAGES)
    d = tmp_path / "put_apple_in_bowl"
    d.mkdir()
    save_scene(cfg, d / "task.yaml")
    return d


def test_apple_chain_carries_the_apple_into_the_bowl(apple_task):
    import torch

    from dexforge.recipes.gendexhand import TaskRunner, TrainOptions

    torch.set_num_threads(1)
    r = TaskRunner(apple_task, TrainOptions(timesteps=64, num_envs=2, pool_episodes=2, progress=False, trial_run=False))
    m = r.train()
    assert [s["pool_successes"] for s in m["stages"]] == [2, 2, 2, 2], m["stages"]
    sim = r.sim
    # the carry really carried it: the move stage's end states hold the apple > 10 cm up, over the bowl,
    # squeezed by >= 2 fingers (the generated move success alone does not check the grip)
    ends = np.load(r.stage_dir(2) / "end_states.npy")
    sim.set_state(ends[:2])
    apple, bowl = sim.object_pos("apple"), sim.object_pos("bowl")  # [N, 3]
    assert apple[:, 2].min() > 0.10, apple
    assert np.linalg.norm(apple[:, :2] - bowl[:, :2], axis=-1).max() < 0.04
    assert (sim.contact_forces("apple")[:, 1:5] > 1.0).sum(-1).min() >= 2
    # after the release the apple settles in the bowl, untouched (checked past the release's success step)
    sim.set_state(np.load(r.stage_dir(3) / "end_states.npy")[:2])
    sim.refreeze()
    for _ in range(40):
        sim.step()
    apple, bowl = sim.object_pos("apple"), sim.object_pos("bowl")
    assert np.linalg.norm(apple[:, :2] - bowl[:, :2], axis=-1).max() < 0.06, apple
    assert apple[:, 2].max() < 0.08, apple  # resting, not still held up
    assert np.linalg.norm(sim.object_linvel("apple"), axis=-1).max() < 0.05
    assert (sim.contact_forces("apple")[:, :5] > 0.05).sum() == 0
