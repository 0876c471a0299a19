"""Generated tasks get a small default domain randomization: worlds differ, within the documented bounds."""

from __future__ import annotations

import numpy as np


def test_default_applies_only_to_unrandomized_scenes():
    from dexforge.scene.config import RandomizationConfig, SceneConfig
    from dexforge.tasks.randomization import (
        OBJECT_POS,
        OBJECT_YAW,
        ROBOT_QPOS,
        apply_default,
        default_randomization,
    )

    cfg = SceneConfig(objects=[{"name": "apple", "asset": "everyday/apple", "pos": [0.1, 0.2, 0.0]}])
    out = apply_default(cfg, default_randomization())
    r = out.randomization
    assert (r.object_pos, r.object_yaw, r.robot_qpos) == (OBJECT_POS, OBJECT_YAW, ROBOT_QPOS)
    assert cfg.randomization == RandomizationConfig()  # the input is not modified
    own = cfg.model_copy(update={"randomization": RandomizationConfig(object_pos=0.05)})
    assert apply_default(own, default_randomization()).randomization.object_pos == 0.05  # a configured one stays
    assert apply_default(cfg, None) is cfg  # None: keep the scene's (identical worlds)


def test_default_randomization_makes_worlds_differ_within_bounds():
    from dexforge.scene.config import SceneConfig
    from dexforge.sim import BatchSim
    from dexforge.tasks.randomization import OBJECT_POS, ROBOT_QPOS, default_randomization

    cfg = SceneConfig(objects=[{"name": "apple", "asset": "everyday/apple", "pos": [0.1, 0.2, 0.0]}],
                      randomization=default_randomization())
    sim = BatchSim.from_scene(cfg, 6, nthread=1, seed=3)
    sim.reset(seed=3)
    xy = sim.object_pos("apple")[:, :2]  # [6, 2]
    assert np.unique(np.round(xy, 6), axis=0).shape[0] == 6  # every world its own apple position
    assert np.abs(xy - np.array([0.1, 0.2])).max() <= OBJECT_POS + 1e-3
    q0 = sim.layout.init_qpos[sim.layout.qpos_adr]
    dq = np.abs(sim.robot_qpos - q0)  # [6, J]
    assert dq.max() <= ROBOT_QPOS + 1e-6 and dq.max() > 0.1 * ROBOT_QPOS
