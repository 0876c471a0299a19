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
