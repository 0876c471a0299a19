"""Reward/success/observation code: templates validate on real batched states; bad code is rejected and
repaired through feedback (replay cassette with a bad and a good answer)."""

from __future__ import annotations

import pytest

from dexforge.rewards import EnvView, StageFacts, StagePrompt, generate_stage_code
from dexforge.sandbox import SandboxRejection


@pytest.fixture(scope="module")
def sim():
    from dexforge.scene.config import SceneConfig
    from dexforge.sim import BatchSim

    cfg = SceneConfig(objects=[
        {"name": "apple", "asset": "everyday/apple", "pos": [0.15, 0.25, 0.0]},
        {"name": "bowl", "asset": "everyday/bowl", "pos": [0.15, -0.2, 0.0]},
        {"name": "cabinet", "asset": "articulated/cabinet", "pos": [0.45, 0.0, 0.0], "quat": [0, 0, 0, 1]},
    ])
    return BatchSim.from_scene(cfg, 4, nthread=1)


def _facts(action: str) -> StageFacts:
    if action in ("open", "close"):
        return StageFacts(action=action, object="cabinet", joint="door_hinge", joint_range=[0.0, 2.0])
    dest = "bowl" if action in ("move", "place", "push", "release") else None
    return StageFacts(action=action, object="apple", dest=dest, object_size=[0.08, 0.08, 0.08])


@pytest.mark.parametrize("action", [a for a in ("approach", "grasp", "lift", "move", "place", "release", "open",
                                                "close", "push", "rotate")])
def test_templates_pass_validation_on_real_states(sim, action):
    from dexforge.fm import get_client

    view = EnvView(sim)
    p = StagePrompt(f"00_{action}", f"{action} it", "task", "both", "scene: {}", facts=_facts(action))
    code = generate_stage_code(get_client("heuristic"), p, sim, view, max_rounds=1)
    assert all(a[-1]["accepted"] for a in code.attempts.values())
    assert code.weights and all(isinstance(v, float) for v in code.weights.values())
    assert set(code.attempts["reward"][-1]["summary"]["terms"]) <= set(code.weights)


def test_whole_task_reward_sums_sub_actions(sim):
    from dexforge.rewards.codegen import extract_weights
    from dexforge.rewards.templates import render_reward

    whole = StageFacts(action="place", object="apple", dest="bowl",
                       actions=[_facts("grasp").to_dict(), _facts("lift").to_dict(), _facts("place").to_dict()])
    w = extract_weights(render_reward(whole))
    assert {k.split("_")[0] for k in w} == {"s0", "s1", "s2"}


BAD = "```python\ndef compute_dense_reward(env, action):\n    d = env.palm_pos[:, 0]\n    return d, {'x': d[:2]}\n```"


def test_bad_reward_rejected_then_repaired_from_cassette(sim, tmp_path):
    """Record a session whose first reward answer has a wrong term shape, replay it, check the repair."""
    from dexforge.fm import RESPONDERS, get_client
    from dexforge.rewards import responders

    cassette = tmp_path / "cassette.jsonl"
    good = responders.answer_reward
    seen = []

    def scripted(req):
        seen.append(req.feedback)
        return BAD if req.attempt == 0 else good(req)

    RESPONDERS.register("reward_code", scripted, overwrite=True)
    try:
        p = StagePrompt("00_grasp", "grasp the apple", "pick up the apple", "hand", "scene: {}", facts=_facts("grasp"))
        rec = generate_stage_code(get_client("heuristic", record=cassette), p, sim, EnvView(sim), max_rounds=3)
    finally:
        RESPONDERS.register("reward_code", good, overwrite=True)
    assert seen[0] is None and "terms['x']" in seen[1] and "shape [4]" in seen[1] and "d[:2]" in seen[1]
    replayed = generate_stage_code(get_client(f"replay:{cassette}"), p, sim, EnvView(sim), max_rounds=3)
    log = replayed.attempts["reward"]
    assert [a["accepted"] for a in log] == [False, True]
    assert "must have shape [4]" in log[0]["reason"]
    assert replayed.reward == rec.reward and "def compute_dense_reward" in replayed.reward
    # one round only: the bad answer exhausts it
    from dexforge.rewards import CodegenError

    with pytest.raises(CodegenError, match="no acceptable reward code after 1 round"):
        generate_stage_code(get_client(f"replay:{cassette}"), p, sim, EnvView(sim), max_rounds=1)


def test_exclusivity_and_nan_are_rejected(sim):
    from dexforge.rewards.codegen import record_states, run_checked
    from dexforge.sandbox import compile_program

    view = EnvView(sim)
    snaps = record_states(sim, view, steps=1)
    both = compile_program("def evaluate(env):\n    s = env.palm_pos[:, 0] > -100\n    return {'success': s, 'fail': s}\n",
                           "success")
    with pytest.raises(SandboxRejection, match="both true"):
        run_checked("success", both, view, snaps, sim.action_dim)
    nan = compile_program("import torch\ndef obs_extra(env):\n    return {'a': env.palm_pos * float('nan')}\n", "obs")
    with pytest.raises(SandboxRejection, match="non-finite"):
        run_checked("obs", nan, view, snaps, sim.action_dim)
