"""Every registered atomic action (``dexforge.actions.ACTIONS``) gets one smoke run through the real pipeline:
the decomposer's stage for it, generated code validated on real states, a tiny PPO budget on its prior, the
prior-alone baseline, evaluation; plus registry invariants (terms <-> weights, control modes that free what
the prior moves, word classification)."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("ompl")

from dexforge.actions import ACTIONS, StepContext, get_action, load_actions  # noqa: E402

load_actions()

# which library object an action acts on (anything else: a free apple next to a bowl)
_SCENES = {
    "open": ("articulated/cabinet", [0.0772, -0.4661, 0.0], [0.9428702722538304, 0.0, 0.0, -0.33316009619999165]),
    "close": ("articulated/cabinet", [0.0772, -0.4661, 0.0], [0.9428702722538304, 0.0, 0.0, -0.33316009619999165]),
    "press": ("functional/spray_bottle", [0.1, 0.2, 0.0], [1.0, 0.0, 0.0, 0.0]),
}
_FREE = ("everyday/apple", [0.1, 0.2, 0.0], [1.0, 0.0, 0.0, 0.0])
_BOWL = {"name": "bowl", "asset": "everyday/bowl", "pos": [0.15, -0.15, 0.0]}


def _ctx(action: str, robot: str = "franka_leap") -> tuple[StepContext, dict]:
    from dexforge.assets.objects import OBJECTS
    from dexforge.tasks.configure import robot_context

    asset, pos, quat = _SCENES.get(action, _FREE)
    name = asset.split("/")[1]
    info = OBJECTS.get(asset).info.as_prompt_dict()
    if OBJECTS.get(asset).info.activation is not None:
        info["activation_joint"] = "trigger"
    target = "bowl" if get_action(action).uses_dest and asset == _FREE[0] else None
    ctx = StepContext(index=0, verb=action, object=name, target=target, text=f"{action} the {name.replace('_', ' ')}",
                      info=info, size=list(info["size_m"]), pos=pos, robot=robot_context(robot))
    obj = {"name": name, "asset": asset, "pos": pos, "quat": quat}
    return ctx, obj


def _task(tmp_path, action: str, robot: str = "franka_leap"):
    from dexforge.scene.config import SceneConfig
    from dexforge.scene.io import save_scene

    ctx, obj = _ctx(action, robot)
    st = {"name": f"00_{action}_{ctx.object}", "instruction": ctx.text, **get_action(action).decompose(ctx)}
    st["method"] = "RL"  # every action as an RL stage on its prior (motion-planning ones too)
    if action == "approach":
        st["target"] = {"object": ctx.object, "anchor": "top", "offset": [0.0, 0.0, 0.10], "approach": "top"}
        st["success"] = "palm within 0.03 m and 15 degrees of the pre-grasp pose at the apple"
    else:
        st.pop("target", None)
    objects = [obj] + ([_BOWL] if obj["asset"] == _FREE[0] else [])
    cfg = SceneConfig(name=f"smoke_{action}", instruction=ctx.text, robot={"name": robot, "base_pos": [-0.5, 0, 0]},
                      objects=objects, stages=[st], randomization={"object_pos": 0.0, "object_yaw": 0.0,
                                                                   "robot_qpos": 0.0})
    d = tmp_path / f"smoke_{action}"
    d.mkdir()
    save_scene(cfg, d / "task.yaml")
    return d


@pytest.mark.slow
@pytest.mark.parametrize("action", ACTIONS.names())
def test_every_action_trains_and_evaluates_on_its_prior(action, tmp_path):
    import torch

    from dexforge.learn.ppo import PPOConfig
    from dexforge.recipes.gendexhand import StageFailedError, TaskRunner, TrainOptions

    torch.set_num_threads(1)
    task = _task(tmp_path, action)
    ppo = PPOConfig(n_steps=4, batch_size=8, n_epochs=1, net_arch=[16])
    r = TaskRunner(task, TrainOptions(timesteps=8, num_envs=2, pool_episodes=2, progress=False, log=False, ppo=ppo,
                                      stage_steps=20, trial_run=False))
    rs = r.stages[0]
    assert rs.facts.action == action and rs.facts.object is not None
    # a prior that moves the palm never runs with the arm frozen
    from dexforge.sim.control import free_joints

    arm = set(r.sim.layout.groups["arm"].tolist())
    assert (arm <= set(free_joints(r.sim.layout, rs.control_mode).tolist())) == get_action(action).prior_moves_arm
    try:
        m = r.train()
        row = m["stages"][0]
    except StageFailedError as exc:  # a single stage from a reset may legitimately succeed nowhere
        assert exc.stage == rs.name and "0/2" in exc.reason and exc.hint
        row = __import__("json").loads((r.stage_dir(0) / "stage.json").read_text())
    assert row["action"] == action and "prior_success_rate" in row and "rl_gain" in row
    assert math.isclose(row["rl_gain"], row["pool_success_rate"] - row["prior_success_rate"], abs_tol=1e-6)
    hist = __import__("json").loads((r.stage_dir(0) / "training.json").read_text())["history"]
    rewards = [v for h in hist for k, v in h.items() if k.startswith("reward/")]
    assert rewards and np.all(np.isfinite(rewards))
    ev = r.evaluate(2)
    assert ev["episodes"] == 2 and ev["per_stage"][0]["entered"] == 2
    assert ev["per_stage"][0]["succeeded"] == round(2 * ev["success_rate"])


@pytest.mark.parametrize("action", ACTIONS.names())
def test_reward_terms_match_config_weights_on_real_states(action, smoke_sim):
    from dexforge.actions import codegen
    from dexforge.rewards.codegen import StageCode, load_stage_functions
    from dexforge.rewards.env_view import EnvView

    sim, facts = smoke_sim(action)
    code = StageCode(codegen.render_reward(facts), codegen.render_success(facts), codegen.render_obs(facts))
    fns = load_stage_functions(code)
    view = EnvView(sim)
    view.refresh()
    total, terms = fns.reward(view, torch_zeros(sim))
    assert set(terms) == set(get_action(action).weights(facts)), "every term has a weight and every weight a term"
    assert total.shape == (sim.num_envs,) and bool(total.isfinite().all())
    out = fns.success(view)
    assert out["success"].dtype == out["fail"].dtype and out["success"].shape == (sim.num_envs,)
    assert not bool((out["success"] & out["fail"]).any())


def torch_zeros(sim):
    import torch

    return torch.zeros((sim.num_envs, sim.action_dim), dtype=torch.float64)


@pytest.fixture(scope="module")
def smoke_sim():
    from dexforge.actions.facts import describe_stage
    from dexforge.scene.config import SceneConfig
    from dexforge.sim import BatchSim

    sims = {}

    def make(action):
        ctx, obj = _ctx(action)
        key = obj["asset"]
        if key not in sims:
            objects = [obj] + ([_BOWL] if key == _FREE[0] else [])
            cfg = SceneConfig(name="smoke", robot={"name": "franka_leap"}, objects=objects)
            sims[key] = (cfg, BatchSim.from_scene(cfg, 2, seed=0))
        cfg, sim = sims[key]
        st = {"name": f"00_{action}_{ctx.object}", "instruction": ctx.text, **get_action(action).decompose(ctx)}
        return sim, describe_stage(st, cfg, sim=sim)

    return make


@pytest.mark.parametrize("robot", ["franka_leap", "ur10e_shadow"])
@pytest.mark.parametrize("action", ACTIONS.names())
def test_decomposed_control_mode_frees_what_the_prior_moves(action, robot):
    from dexforge.sim.control import MODE_GROUPS

    ctx, _ = _ctx(action, robot)
    st = get_action(action).decompose(ctx)
    assert st["method"] in ("RL", "motion_planning") and st["success"].strip()
    groups = MODE_GROUPS[st["control_joint"]]
    if get_action(action).prior_moves_arm:
        assert "arm" in groups or st["control_joint"] == "lift_inspire", (action, st["control_joint"])


@pytest.mark.parametrize(("sentence", "action"), [
    ("turn the bottle upside down", "pour"), ("pour the water into the bowl", "pour"), ("tilt the mug", "pour"),
    ("push the button", "press"), ("press the trigger of the spray bottle", "press"), ("pull the drawer", "pull"),
    ("rotate the cube in the hand", "rotate"), ("put the apple in the bowl", "place"),
    ("slide the block to the plate", "push"), ("shut the microwave", "close"), ("let go of the apple", "release"),
])
def test_classify_reads_the_registry_words(sentence, action):
    from dexforge.actions.facts import classify_action

    assert classify_action("", sentence) == action


def test_step_action_maps_proposal_verbs():
    from dexforge.tasks.decompose import step_action

    assert step_action("rotate", "bowl", "rotate the bottle over the bowl", False) == "pour"
    assert step_action("rotate", None, "turn the bottle upside down", False) == "pour"
    assert step_action("rotate", None, "rotate the cube", False) == "rotate"
    assert step_action("push", None, "push the drawer shut", True) == "close"
    assert step_action("push", "plate", "push the block", False) == "push"


def test_unknown_action_error_lists_the_registry():
    from dexforge.errors import ConfigError

    with pytest.raises(ConfigError, match="unknown action 'wipe'.*known: approach"):
        get_action("wipe")


def test_pour_parses_upside_down_and_degrees():
    from dexforge.rewards.stage_info import StageFacts

    spec, f = get_action("pour"), StageFacts(action="pour", object="bottle")
    from dexforge.actions.facts import parse_numbers

    s = "the bottle is turned upside down while held"
    spec.parse(f, s, parse_numbers(s))
    assert math.isclose(f.angle, math.radians(160))
    s = "the bottle is tilted more than 45 degrees"
    spec.parse(f, s, parse_numbers(s))
    assert math.isclose(f.angle, math.radians(45))


def test_a_stage_no_action_matches_is_refused_naming_it():
    from dexforge.actions.facts import describe_stage
    from dexforge.errors import ConfigError
    from dexforge.scene.config import SceneConfig

    cfg = SceneConfig(objects=[{"name": "towel", "asset": "everyday/sponge", "pos": [0.1, 0.1, 0.0]}])
    with pytest.raises(ConfigError, match="'fold the towel'.*actions: approach"):
        describe_stage({"name": "00_fold_towel", "instruction": "fold the towel", "method": "RL"}, cfg)
    f = describe_stage({"name": "00_fold_towel", "instruction": "grab the towel", "method": "RL"}, cfg)
    assert f.action == "grasp" and f.object == "towel"
