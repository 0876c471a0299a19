"""Family-level decomposition and priors (issue 11 item 3): what the offline generator writes for the press,
close and store families, and where the close prior sends the palm (unit level: no training)."""

from __future__ import annotations

import numpy as np
import pytest

from dexforge.tasks.instruction import expand_instruction
from dexforge.tasks.library import library_context

LIB = library_context()


def _verbs(p: dict) -> list[str]:
    return [s["action"] for s in p["steps"]]


def test_a_button_is_pressed_from_above_without_a_grasp():
    p = expand_instruction("press the button on the air duster", LIB, seed=0)
    assert _verbs(p) == ["approach", "press"]


def test_a_trigger_is_still_grasped_before_it_is_pulled():
    p = expand_instruction("press the trigger of the spray bottle", LIB, seed=0)
    assert _verbs(p)[:2] == ["approach", "grasp"]


def test_store_grasps_the_handle_and_lets_it_go_before_carrying():
    p = expand_instruction("store the rubik cube in the drawer", LIB, seed=0)
    assert _verbs(p)[:5] == ["approach", "grasp", "pull", "release", "approach"]
    assert [s["object"] for s in p["steps"][:5]] == ["drawer"] * 4 + ["rubik_cube"]


def test_the_approach_before_a_press_targets_the_button_from_above():
    from dexforge.actions import StepContext, get_action, load_actions
    from dexforge.actions.approach import PRESS_CLEARANCE
    from dexforge.assets.objects import OBJECTS
    from dexforge.tasks.configure import robot_context

    load_actions()
    info = OBJECTS.get("functional/air_duster").info.as_prompt_dict()
    ctx = StepContext(index=0, verb="approach", object="air_duster", target=None, text="approach the air duster",
                      info=info, size=list(info["size_m"]), pos=[0.1, 0.0, 0.0], robot=robot_context("ur10e_shadow"),
                      next_verb="press")
    st = get_action("approach").decompose(ctx)
    assert st["target"] == {"object": "air_duster", "site": "activation", "offset": [0.0, 0.0, PRESS_CLEARANCE],
                            "approach": "top"}
    ctx.next_verb = "grasp"
    assert "site" not in get_action("approach").decompose(ctx)["target"]


@pytest.fixture(scope="module")
def drawer_sim():
    from dexforge.scene.config import SceneConfig
    from dexforge.sim import BatchSim

    cfg = SceneConfig(robot={"name": "ur10e_shadow"}, objects=[
        {"name": "drawer", "asset": "articulated/drawer", "pos": [0.25, 0.0, 0.0], "quat": [0, 0, 0, 1],
         "joint_state": {"drawer_slide": 0.15}},
        {"name": "air_duster", "asset": "functional/air_duster", "pos": [0.05, 0.3, 0.0]}])
    return BatchSim.from_scene(cfg, 2, nthread=1)


def test_push_shut_sends_the_palm_past_the_closed_handle(drawer_sim):
    from dexforge.actions.close import PUSH_MARGIN, PushShut

    sim = drawer_sim
    handle_fn = lambda s: s.handle_pos("drawer", "drawer_slide")  # noqa: E731
    prim = PushShut(sim, "drawer", "drawer_slide", None, point_fn=handle_fn, goal_q=0.0)
    prim.reset(np.arange(2))
    q = sim.joint_qpos("drawer", "drawer_slide")  # [N]
    close_dir = -prim.axis  # [N, 3] the slide axis points toward open
    closed_handle = handle_fn(sim) + close_dir * q[:, None]  # [N, 3] where the handle is once shut
    goal, _ = prim.palm_goal(np.ones(2))  # [N, 3]
    past = ((goal - closed_handle) * close_dir).sum(-1)  # [N] metres beyond the closed handle
    gap = ((handle_fn(sim) - sim.palm_pos) * close_dir).sum(-1)
    assert np.all(q > 0.1)
    # the gap the palm has to close first is added to the travel: the palm ends PUSH_MARGIN past the shut handle
    assert past == pytest.approx(PUSH_MARGIN + np.clip(-gap, 0.0, None), abs=1e-6)


def test_press_goes_before_the_button_then_along_its_actuation_direction(drawer_sim):
    from dexforge.actions.press import PRESS_DEPTH, actuation_dir
    from dexforge.control.primitives import Press

    sim = drawer_sim
    site = lambda s: s.site_pos("air_duster", "activation")  # noqa: E731
    prim = Press(sim, site, None, depth=PRESS_DEPTH, dir_fn=actuation_dir("air_duster"), lead=0.02)
    prim.reset(np.arange(2))
    a = actuation_dir("air_duster")(sim)  # [N, 3]
    assert a == pytest.approx(np.tile([0.0, 0.0, -1.0], (2, 1)), abs=1e-6)  # an upright can: pressed down
    tip = sim.fingertip_pos[:, 1]  # [N, 3] index fingertip
    # palm travel = fingertip travel (the posture is held): 2 cm above the button, then PRESS_DEPTH below it
    assert tip + prim.pre == pytest.approx(site(sim) + np.array([0.0, 0.0, 0.02]), abs=1e-6)
    assert tip + prim.offset == pytest.approx(site(sim) - np.array([0.0, 0.0, PRESS_DEPTH]), abs=1e-6)


@pytest.mark.parametrize("dest,height", [("everyday/book", 0.07), ("everyday/bowl", 0.12), ("everyday/plate", 0.12)])
def test_carry_ends_lower_over_a_flat_support_than_over_a_container(dest, height):
    from dexforge.actions import StepContext, get_action, load_actions
    from dexforge.assets.objects import OBJECTS
    from dexforge.tasks.configure import robot_context

    load_actions()
    info = OBJECTS.get("everyday/block").info.as_prompt_dict()
    ctx = StepContext(index=2, verb="move", object="block", target="dest", text="move the block above it", info=info,
                      size=list(info["size_m"]), pos=[0.1, 0.0, 0.0], robot=robot_context("franka_leap"),
                      target_info=OBJECTS.get(dest).info.as_prompt_dict())
    assert get_action("move").decompose(ctx)["target"]["offset"] == [0.0, 0.0, height]
