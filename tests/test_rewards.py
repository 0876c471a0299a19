"""Reward/success/observation code: templates validate on real batched states; bad code is rejected and
repaired through feedback (replay cassette with a bad and a good answer)."""

from __future__ import annotations

import numpy as np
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
    code = generate_stage_code(get_client("heuristic"), p, sim, view, max_rounds=1, trial=False)
    assert all(a[-1]["accepted"] for a in code.attempts.values())
    assert code.weights and all(isinstance(v, float) for v in code.weights.values())
    assert set(code.attempts["reward"][-1]["summary"]["terms"]) <= set(code.weights)


def test_whole_task_reward_sums_sub_actions(sim):
    from dexforge.actions.codegen import render_reward
    from dexforge.rewards.codegen import extract_weights

    whole = StageFacts(action="place", object="apple", dest="bowl",
                       actions=[_facts("grasp").to_dict(), _facts("lift").to_dict(), _facts("place").to_dict()])
    w = extract_weights(render_reward(whole))
    assert {k.split("_")[0] for k in w} == {"s0", "s1", "s2"}


BAD = "```python\ndef compute_dense_reward(env, action):\n    d = env.palm_pos[:, 0]\n    return d, {'x': d[:2]}\n```"


def test_bad_reward_rejected_then_repaired_from_cassette(sim, tmp_path):
    """Record a session whose first reward answer has a wrong term shape, replay it, check the repair."""
    from dexforge.actions import responders
    from dexforge.fm import RESPONDERS, get_client

    cassette = tmp_path / "cassette.jsonl"
    good = responders.answer_reward
    seen = []

    def scripted(req):
        seen.append(req.feedback)
        return BAD if req.attempt == 0 else good(req)

    RESPONDERS.register("reward_code", scripted, overwrite=True)
    try:
        p = StagePrompt("00_grasp", "grasp the apple", "pick up the apple", "hand", "scene: {}", facts=_facts("grasp"))
        rec = generate_stage_code(get_client("heuristic", record=cassette), p, sim, EnvView(sim), max_rounds=3, trial=False)
    finally:
        RESPONDERS.register("reward_code", good, overwrite=True)
    assert seen[0] is None and "terms['x']" in seen[1] and "shape [4]" in seen[1] and "d[:2]" in seen[1]
    replayed = generate_stage_code(get_client(f"replay:{cassette}"), p, sim, EnvView(sim), max_rounds=3, trial=False)
    log = replayed.attempts["reward"]
    assert [a["accepted"] for a in log] == [False, True]
    assert "must have shape [4]" in log[0]["reason"]
    assert replayed.reward == rec.reward and "def compute_dense_reward" in replayed.reward
    # one round only: the bad answer exhausts it
    from dexforge.rewards import CodegenError

    with pytest.raises(CodegenError, match="no acceptable reward code after 1 round"):
        generate_stage_code(get_client(f"replay:{cassette}"), p, sim, EnvView(sim), max_rounds=1, trial=False)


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


def test_streak_counts_consecutive_steps_and_restarts_on_new_episode():
    from types import SimpleNamespace

    import torch

    from dexforge.rewards.env_view import EnvView

    src = SimpleNamespace(episode_step=np.array([0, 0]))
    env = EnvView(src)
    seq = [([True, True], [1, 1]), ([True, False], [2, 0]), ([True, True], [3, 1])]
    for t, (cond, want) in enumerate(seq):
        src.episode_step = np.array([t, t])
        env.refresh()
        assert env.streak("hold", torch.tensor(cond)).tolist() == want
        assert env.streak("hold", torch.tensor(cond)).tolist() == want  # a repeated call in the step is harmless
    src.episode_step = np.array([0, 3])  # world 0 started a new episode
    env.refresh()
    assert env.streak("hold", torch.tensor([True, True])).tolist() == [1, 2]


def test_grasp_success_needs_thumb_fingers_and_a_held_object_for_the_stated_time():
    import torch

    from dexforge.actions.codegen import render_success
    from dexforge.rewards.stage_info import StageFacts

    src = render_success(StageFacts(action="grasp", object="apple", min_contacts=3, hold_s=0.5))
    ns: dict = {}
    exec(compile(src, "evaluate.py", "exec"), ns)  # noqa: S102 - our own template

    class Env(EnvView):  # the API the code reads, over hand-set tensors
        def __init__(self):
            super().__init__(None)
            self.t, self.cf, self.v = 0, torch.zeros(2, 6), torch.zeros(2, 3)

        episode_step = property(lambda self: torch.tensor([self.t, self.t]))
        dt = 0.05
        fingertip_pos = property(lambda self: torch.zeros(2, 5, 3, dtype=torch.float64))
        palm_pos = property(lambda self: torch.zeros(2, 3, dtype=torch.float64))
        contact_forces = lambda self, o: self.cf  # noqa: E731
        object_linvel = lambda self, o: self.v  # noqa: E731
        object_pos = lambda self, o: torch.tensor([[0.0, 0.0, -0.03]] * 2, dtype=torch.float64)  # noqa: E731
        start_object_pos = object_pos
        penetration = lambda self, name=None: torch.zeros(2)  # noqa: E731

    env = Env()
    env.cf[0, :3] = 1.0  # world 0: thumb + 2 fingers
    env.cf[1, 1:4] = 1.0  # world 1: three fingers, no thumb
    env.v[0, 0] = 0.2  # world 0 slips for the first 5 steps
    hist = []
    for t in range(20):
        env.t = t
        if t == 5:
            env.v[0, 0] = 0.0
        hist.append(ns["evaluate"](env)["success"].tolist())
    first = next(t for t, h in enumerate(hist) if h[0])
    assert first == 5 + 10 - 1  # 0.5 s = 10 control steps of a held, still object
    assert not any(h[1] for h in hist)  # no thumb: never a grasp


def test_stage_facts_parse_the_hold_time():
    from dexforge.actions.facts import describe_stage
    from dexforge.scene.config import SceneConfig

    cfg = SceneConfig(name="t", objects=[{"name": "apple", "asset": "everyday/apple", "pos": [0, 0, 0]}],
                      stages=[{"instruction": "grasp the apple", "method": "RL", "control_joint": "hand",
                               "success": "at least three fingertips touch the apple and it does not slip for 0.5 s"}])
    f = describe_stage(cfg.stages[0], cfg)
    assert (f.action, f.min_contacts, f.hold_s) == ("grasp", 3, 0.5)


class _FakeEnv(EnvView):
    """The API the success code reads, over hand-set tensors for 4 worlds (apple carried to a bowl)."""

    def __init__(self):
        import torch

        super().__init__(None)
        self.t = 0
        self.pos = {"apple": torch.zeros(4, 3, dtype=torch.float64), "bowl": torch.zeros(4, 3, dtype=torch.float64)}
        self.start = torch.zeros(4, 3, dtype=torch.float64)
        self.cf, self.v = torch.zeros(4, 6, dtype=torch.float64), torch.zeros(4, 3, dtype=torch.float64)
        self.tips = torch.zeros(4, 5, 3, dtype=torch.float64)

    episode_step = property(lambda self: np.full(4, self.t))
    dt = 0.05
    fingertip_pos = property(lambda self: self.tips)  # [4, 5, 3]
    palm_pos = property(lambda self: self.tips[:, 0])
    contact_forces = lambda self, o: self.cf  # noqa: E731
    object_linvel = lambda self, o: self.v  # noqa: E731
    object_pos = lambda self, o: self.pos[o]  # noqa: E731
    start_object_pos = lambda self, o: self.start  # noqa: E731
    joint_names = lambda self, o: []  # noqa: E731 - a bowl: no joints (the drawer branch of the destination)
    penetration = lambda self, name=None: __import__("torch").zeros(4, dtype=__import__("torch").float64)  # noqa: E731

    def run(self, src: str, steps: int = 1) -> list[tuple[list[bool], list[bool]]]:
        ns: dict = {}
        exec(compile(src, "evaluate.py", "exec"), ns)  # noqa: S102 - our own template
        out = []
        for t in range(steps):
            self.t = t
            self.refresh()
            r = ns["evaluate"](self)
            s, f = r["success"].tolist(), r["fail"].tolist()
            assert not any(a and b for a, b in zip(s, f, strict=True))  # exclusive
            out.append((s, f))
        return out


def test_move_success_needs_the_object_held_above_the_destination_at_the_target_height():
    from dexforge.actions.codegen import render_success

    f = StageFacts(action="move", object="apple", dest="bowl", object_size=[0.08] * 3, dest_size=[0.16, 0.16, 0.06],
                   target_height=0.18)
    env = _FakeEnv()
    env.pos["bowl"][:, :2] = 0.3
    env.pos["apple"][:] = env.pos["bowl"] + np.array([0.01, 0.0, 0.18])  # every world right over the bowl
    env.pos["apple"][2, 2] = 0.075  # world 2: low, inside the bowl's rim height
    env.pos["apple"][3, 2] = 0.30  # world 3: far above the target height
    env.tips[:] = env.pos["apple"][:, None] + 0.04
    env.cf[:, :4] = 5.0  # thumb + 3 fingers
    env.cf[1] = 0.0  # world 1: flung over the bowl, nobody holds it
    (s, fl), = env.run(render_success(f))
    assert s == [True, False, False, False] and fl == [False] * 4
    # the old horizontal-only check would pass all four
    env.pos["apple"][0, 0] += 0.05  # 6 cm off horizontally: not over the bowl
    assert env.run(render_success(f))[0][0][0] is False


def test_release_success_needs_no_contact_and_the_object_resting_in_the_destination():
    from dexforge.actions.codegen import render_success
    from dexforge.actions.release import REST_STEPS

    f = StageFacts(action="release", object="apple", dest="bowl", object_size=[0.08] * 3, dest_size=[0.16, 0.16, 0.06])
    env = _FakeEnv()
    env.pos["bowl"][:, :2] = 0.3
    env.pos["apple"][:] = env.pos["bowl"] + np.array([0.01, 0.0, 0.01])  # resting in the bowl
    env.pos["apple"][1, 0] += 0.12  # world 1: flung past the bowl, resting on the table
    env.v[2, 2] = -0.4  # world 2: still falling through the bowl
    env.cf[3, 5] = 2.0  # world 3: the palm still touches it (fingertips away)
    env.tips[:] = env.pos["apple"][:, None] + np.array([0.0, 0.0, 0.15])  # the hand is open, above
    env.start[:] = env.pos["bowl"] + np.array([0.0, 0.0, 0.18])  # released from where the carry held it
    hist = env.run(render_success(f), steps=REST_STEPS + 2)
    first = next(t for t, (s, _) in enumerate(hist) if s[0])
    assert first == REST_STEPS - 1  # resting for REST_STEPS control steps, not at the first still instant
    assert not any(s[1] or s[2] or s[3] for s, _ in hist)
    assert not any(any(fl) for _, fl in hist)
    env.pos["apple"][0, 2] = env.pos["bowl"][0, 2] - 0.1  # fell off the table: a failure
    assert env.run(render_success(f))[0][1][0]
