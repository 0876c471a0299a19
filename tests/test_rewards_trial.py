"""Model-written stage code runs first in the sandbox's separate, resource-limited process on a real batched
state (``docs/sandbox.md``: trial run first): code that would exhaust memory is rejected there, fed back, and
never called in-process; accepted code reaches the in-process checks."""

from __future__ import annotations

import pytest

from dexforge.rewards import EnvView, StageFacts

# 12000 x 12000 x 2 float64 = 2.3 GB: over the trial child's 1 GB address-space allowance
HOG = ("```python\nimport torch\n\ndef compute_dense_reward(env, action):\n"
       "    big = torch.ones((12000, 12000, 2), dtype=torch.float64)\n"
       "    d = env.palm_pos[:, 0] * big[0, 0, 0]\n    return d, {'x': d}\n```")


@pytest.fixture(scope="module")
def sim():
    from dexforge.scene.config import SceneConfig
    from dexforge.sim import BatchSim

    cfg = SceneConfig(objects=[{"name": "apple", "asset": "everyday/apple", "pos": [0.15, 0.25, 0.0]}])
    return BatchSim.from_scene(cfg, 3, nthread=1)


def test_memory_hog_is_rejected_in_the_trial_child_and_never_runs_in_process(sim, monkeypatch):
    from dexforge.actions import codegen as templates
    from dexforge.rewards import codegen
    from dexforge.sandbox import SandboxRejection

    calls = []
    real = codegen.run_checked

    def spy(kind, fn, *a, **k):
        calls.append(kind)
        return real(kind, fn, *a, **k)

    monkeypatch.setattr(codegen, "run_checked", spy)
    view = EnvView(sim)
    snaps = codegen.record_states(sim, view, steps=2)
    log: list = []
    validate = codegen.validator("reward", view, snaps, sim.action_dim, log, trial=True)
    with pytest.raises(SandboxRejection) as exc:
        validate(HOG.removeprefix("```python\n").removesuffix("```"))
    assert exc.value.stage == "run" and ("memory" in exc.value.reason or "alloc" in exc.value.reason), exc.value
    assert calls == [] and log[-1]["accepted"] is False  # never called in-process
    good = templates.render_reward(StageFacts(action="grasp", object="apple", object_size=[0.08] * 3))
    validate(good)
    assert calls == ["reward"] and log[-1]["accepted"] is True and "tips" in log[-1]["summary"]["terms"]


def test_trial_sees_the_real_state_and_the_stage_target(sim):
    """Code that is only wrong on the real env API (a missing object) fails in the child with its line."""
    from dexforge.rewards.codegen import trial_check
    from dexforge.rewards.env_view import StateSnapshot
    from dexforge.sandbox import SandboxRejection

    view = EnvView(sim)
    snap = StateSnapshot.capture(sim)
    bad = "def obs_extra(env):\n    return {'d': env.object_pos('pear') - env.palm_pos}\n"
    with pytest.raises(SandboxRejection, match="pear") as exc:
        trial_check("obs", bad, snap, view, sim.action_dim)
    assert exc.value.stage == "run" and "line 2" in exc.value.reason
    view.set_target(sim.palm_pos.copy(), sim.palm_quat.copy())
    tgt = "def obs_extra(env):\n    return {'t': env.target_pos - env.palm_pos}\n"
    trial_check("obs", tgt, snap, view, sim.action_dim)
