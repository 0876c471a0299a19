"""release onto a flat support (stack): the set-down prior, its control mode, the resting test of an object on its
side, and the carry's lift segment that ignores the destination (issue 11, stack on both robots)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from dexforge.actions import StepContext, get_action, load_actions
from dexforge.assets.objects import OBJECTS
from dexforge.rewards.stage_info import StageFacts

load_actions()


def _ctx(target_asset: str | None, *, articulated: bool = False) -> StepContext:
    from dexforge.tasks.configure import robot_context

    info = OBJECTS.get("everyday/block").info.as_prompt_dict()
    if articulated:
        info = OBJECTS.get("articulated/drawer").info.as_prompt_dict()
    return StepContext(index=3, verb="release", object="drawer" if articulated else "block",
                       target=None if target_asset is None else "dest", text="release it", info=info,
                       size=list(info["size_m"]), pos=[0.1, 0.0, 0.0], robot=robot_context("franka_leap"),
                       target_info=None if target_asset is None else OBJECTS.get(target_asset).info.as_prompt_dict())


@pytest.mark.parametrize("dest,mode", [("everyday/book", "both"), ("everyday/bowl", "hand"),
                                       ("everyday/plate", "hand"), (None, "hand")])
def test_release_onto_a_flat_support_frees_the_arm(dest, mode):
    # the set-down prior lowers and lifts the palm, so its stage must leave the arm free; into a container (bowl,
    # plate) or on the table the hand opens where the carry ended, arm frozen
    assert get_action("release").decompose(_ctx(dest))["control_joint"] == mode


def test_letting_go_of_a_handle_keeps_the_arm_frozen():
    assert get_action("release").decompose(_ctx(None, articulated=True))["control_joint"] == "hand"


@pytest.fixture(scope="module")
def stack_sim():
    from dexforge.scene.config import SceneConfig
    from dexforge.sim import BatchSim

    cfg = SceneConfig(robot={"name": "franka_leap"}, objects=[
        {"name": "block", "asset": "everyday/block", "pos": [0.05, 0.0, 0.0]},
        {"name": "book", "asset": "everyday/book", "pos": [0.05, 0.25, 0.0]},
        {"name": "bowl", "asset": "everyday/bowl", "pos": [0.05, -0.25, 0.0]}])
    return BatchSim.from_scene(cfg, 1, nthread=1)


def _init_q(sim):
    lay = sim.layout
    return np.clip(lay.init_qpos[lay.qpos_adr], lay.joint_range[:, 0], lay.joint_range[:, 1])


def test_the_release_prior_sets_down_on_a_book_and_opens_in_place_over_a_bowl(stack_sim):
    from dexforge.actions.release import SET_DOWN_CLEARANCE
    from dexforge.control import primitives as P

    sim = stack_sim
    spec = get_action("release")
    book = StageFacts(action="release", object="block", dest="book")
    prim = spec.prior(sim, None, book, _init_q(sim), P.PrimitiveConfig())
    assert isinstance(prim, P.SetDown)
    # the drop puts the block's bottom SET_DOWN_CLEARANCE above the book's top (3 cm): from the table it is
    # negative (the block is below that), which the prior clips to 0
    want = sim.object_pos("block")[:, 2] - (sim.object_pos("book")[:, 2] + 0.03) - SET_DOWN_CLEARANCE
    assert prim.drop_fn(sim) == pytest.approx(want, abs=1e-9)
    prim.reset(np.arange(1))
    assert prim.drop == pytest.approx([0.0])
    bowl = StageFacts(action="release", object="block", dest="bowl")
    assert type(spec.prior(sim, None, bowl, _init_q(sim), P.PrimitiveConfig())) is P.Release


def test_set_down_lowers_opens_then_lifts_the_open_hand(stack_sim):
    from dexforge.control import primitives as P

    sim = stack_sim
    sim.reset(seed=0)
    sim.set_control_mode("both")
    open_q = _init_q(sim)
    cfg = P.PrimitiveConfig(close_steps=10)
    prim = P.SetDown(sim, open_q, lambda s: np.full(s.num_envs, 0.05), cfg, rise=0.06, lower_steps=20)
    ids = np.arange(1)
    prim.reset(ids)
    z0 = float(sim.palm_pos[0, 2])
    hand = prim.hand
    grip = P.squeeze_posture(sim, prim.start_q, prim.squeeze)
    zs, hands = [], []
    for _ in range(20 + 10 + 10 + 10 + 20 + 15):
        tg = prim.targets()
        hands.append(tg[0, hand].copy())
        sim.set_joint_targets(tg)
        sim.step()
        zs.append(float(sim.palm_pos[0, 2]))
    # lowering: the palm ends 5 cm down, the hand still at its (squeezed) grip targets
    assert zs[29] == pytest.approx(z0 - 0.05, abs=0.01)
    assert hands[29] == pytest.approx(grip[0, hand], abs=1e-9)
    # opening: the hand targets reach the open posture; the lift then raises the palm 6 cm with the hand open
    assert hands[49] == pytest.approx(open_q[hand], abs=1e-9)
    assert zs[-1] == pytest.approx(z0 - 0.05 + 0.06, abs=0.01)
    assert hands[-1] == pytest.approx(open_q[hand], abs=1e-9)


def test_an_object_resting_on_its_side_counts_as_on_the_support():
    from dexforge.actions.release import RIM_CLEARANCE, side_lift

    f = StageFacts(action="release", object="block", dest="book", object_size=[0.05, 0.05, 0.05],
                   dest_size=[0.23, 0.155, 0.03])
    # the ur10e_shadow grasp turns the block 90 deg: on the book its origin (a face's centre) is 5.5 cm above the
    # book's base; the height bound is the book's top + clearance + half the block's larger horizontal extent
    assert side_lift(f) == pytest.approx(0.025)
    src = get_action("release").success_source(f)
    assert f"< {0.03 + RIM_CLEARANCE + 0.025:.4f})" in src
    assert side_lift(StageFacts(action="release", object="block", dest="book")) == 0.0


def test_the_carry_lift_ignores_the_destination_and_the_carry_does_not():
    facts = StageFacts(action="move", object="block", dest="book")
    rs = SimpleNamespace(name="02_move_block", facts=facts, pregrasp=True,
                         target={"object": "book", "anchor": "top", "offset": [0.0, 0.0, 0.07], "approach": "top"})
    lift, carry = get_action("move").plan_segments(rs)
    assert (lift.name, carry.name) == ("lift", "carry")
    # the ur10e_shadow forearm rests on the book beside the block: its lift started "in collision" (move 1/16)
    assert lift.ignore_objects == ["block", "book"]
    assert carry.ignore_objects == ["block"]


# ------------------------------------------------------------------------------------------------ store


@pytest.fixture(scope="module")
def store_sim():
    from dexforge.scene.config import SceneConfig
    from dexforge.sim import BatchSim

    cfg = SceneConfig(robot={"name": "ur10e_shadow"}, objects=[
        {"name": "drawer", "asset": "articulated/drawer", "pos": [0.25, -0.3, 0.0], "quat": [0, 0, 0, 1],
         "joint_state": {"drawer_slide": 0.15}},
        {"name": "rubik_cube", "asset": "everyday/rubik_cube", "pos": [0.25, -0.3, 0.40]},  # above the chest
        {"name": "block", "asset": "everyday/block", "pos": [0.05, 0.2, 0.0]}])
    return BatchSim.from_scene(cfg, 1, nthread=1)


def test_release_into_a_drawer_frees_the_arm_and_sets_down_on_the_first_surface_below(store_sim):
    from dexforge.actions.release import SET_DOWN_CLEARANCE, support_drop
    from dexforge.control import primitives as P

    ctx = _ctx("articulated/drawer")
    assert get_action("release").decompose(ctx)["control_joint"] == "both"
    sim = store_sim
    f = StageFacts(action="release", object="rubik_cube", dest="drawer")
    prim = get_action("release").prior(sim, None, f, _init_q(sim), P.PrimitiveConfig())
    assert isinstance(prim, P.SetDown) and prim.max_drop == pytest.approx(0.3)
    # a straight ray down from the cube's bottom meets the chest's top (25 cm): the palm lowers the cube to
    # SET_DOWN_CLEARANCE above it; the cube's own geoms are not hit
    from dexforge.control.targets import geoms_aabb

    bottom = geoms_aabb(sim.model, sim.world_data(0), sim.layout.objects["rubik_cube"].geom_ids)[0][2]
    chest_top = geoms_aabb(sim.model, sim.world_data(0), sim.layout.objects["drawer"].geom_ids)[1][2]
    assert chest_top == pytest.approx(0.25, abs=0.005)
    assert support_drop("rubik_cube")(sim)[0] == pytest.approx(bottom - chest_top - SET_DOWN_CLEARANCE, abs=1e-3)


def test_the_carry_into_a_drawer_lifts_to_the_target_height_then_runs_a_palm_line(store_sim):
    from dexforge.actions._carry import INTO_DRAWER_STEPS, lift_goal
    from dexforge.actions.goals import CARRY_LIFT
    from dexforge.control.targets import resolve_target_pose

    sim = store_sim
    inside = {"object": "drawer", "inside": "drawer_slide", "open_q": 0.168, "anchor": "top",
              "offset": [0.0, 0.0, 0.07], "approach": "top"}
    rs = SimpleNamespace(name="06_move", facts=StageFacts(action="move", object="block", dest="drawer"),
                         pregrasp=True, target=inside)
    lift, carry = get_action("move").plan_segments(rs)
    point, _ = resolve_target_pose(sim.scene, sim.world_data(0), inside)
    pos, quat = lift_goal(sim, 0, rs)
    # the block on the table, the target 7 cm over the 25 cm chest: the lift goes all the way up, then a slow
    # horizontal Cartesian line (a planned carry swung the arm 1.8 m high and the cube crept out)
    assert pos[2] - sim.palm_pos[0, 2] == pytest.approx(point[2] - sim.object_pos("block")[0, 2], abs=1e-9)
    assert pos[:2] == pytest.approx(sim.palm_pos[0, :2]) and quat == pytest.approx(sim.palm_quat[0])
    assert carry.cartesian and carry.cartesian_steps == INTO_DRAWER_STEPS
    onto = SimpleNamespace(name="02_move", facts=StageFacts(action="move", object="block", dest="rubik_cube"),
                           pregrasp=True, target={"object": "rubik_cube", "anchor": "top", "offset": [0, 0, 0.3]})
    lift2, carry2 = get_action("move").plan_segments(onto)
    assert lift_goal(sim, 0, onto)[0][2] - sim.palm_pos[0, 2] == pytest.approx(CARRY_LIFT)
    assert not carry2.cartesian


def test_store_marks_the_cube_approach_from_home_and_not_the_handle_approach():
    from dexforge.tasks.instruction import expand_instruction
    from dexforge.tasks.library import library_context

    p = expand_instruction("store the rubik cube in the drawer", library_context(), seed=0)
    assert [s["action"] for s in p["steps"]][4] == "approach"
    from dexforge.tasks.configure import robot_context

    info = OBJECTS.get("everyday/rubik_cube").info.as_prompt_dict()
    ctx = StepContext(index=4, verb="approach", object="rubik_cube", target=None, text="approach the rubik cube",
                      info=info, size=list(info["size_m"]), pos=[0.1, 0.0, 0.0], robot=robot_context("ur10e_shadow"),
                      next_verb="grasp")
    assert get_action("approach").decompose(ctx)["target"]["from_home"] is True
    ctx.index = 0
    assert "from_home" not in get_action("approach").decompose(ctx)["target"]


def test_an_approach_after_other_steps_rises_then_walks_the_arm_back_to_its_home_joints(store_sim):
    from dexforge.actions.approach import CLEAR_RISE, HOME_STEPS, clear_goal, home_goal

    sim = store_sim
    sim.reset(seed=0)
    tgt = {"object": "block", "anchor": "top", "offset": [0, 0, 0.1], "approach": "top"}
    rs = SimpleNamespace(name="04_approach", facts=StageFacts(action="approach", object="block"), pregrasp=True,
                         target={**tgt, "from_home": True})
    names = [s.name for s in get_action("approach").plan_segments(rs)]
    assert names == ["clear"] + [f"home{k}" for k in range(1, HOME_STEPS + 1)] + ["standoff", "final_approach"]
    rs0 = SimpleNamespace(name="00_approach", facts=rs.facts, pregrasp=True, target=tgt)  # a first step: no home
    assert [s.name for s in get_action("approach").plan_segments(rs0)] == ["standoff", "final_approach"]
    pos, quat = clear_goal(sim, 0)
    assert pos == pytest.approx(sim.palm_pos[0] + np.array([0.0, 0.0, CLEAR_RISE]))
    assert quat == pytest.approx(sim.palm_quat[0])
    # move the arm away from home, then: the last home segment's goal is the palm pose at the home joints, the
    # first one's the palm pose 1/HOME_STEPS of the way there (forward kinematics of those joints)
    sim.set_control_mode("both")
    arm = np.asarray(sim.layout.groups["arm"])
    tg = sim.targets.copy()
    tg[0, arm[0]] += 0.6
    for _ in range(60):
        sim.set_joint_targets(tg)
        sim.step()
    import mujoco

    lay = sim.layout
    adr = lay.qpos_adr[arm]
    home_q, now_q = lay.init_qpos[adr], sim.world_data(0).qpos[adr].copy()
    assert np.abs(now_q - home_q).max() > 0.5

    def palm_at(q):
        d = sim.world_data(0)
        d.qpos[adr] = q
        mujoco.mj_kinematics(sim.model, d)
        return d.site_xpos[lay.palm_site_id].copy()

    assert home_goal(HOME_STEPS)(sim, 0)[0] == pytest.approx(palm_at(home_q), abs=1e-9)
    assert home_goal(1)(sim, 0)[0] == pytest.approx(palm_at(now_q + (home_q - now_q) / HOME_STEPS), abs=1e-9)
    assert np.linalg.norm(home_goal(HOME_STEPS)(sim, 0)[0] - sim.palm_pos[0]) > 0.1
