"""The critic finds planted defects in a simulated scene and the refine loop repairs them."""

import math

import numpy as np
import pytest

from dexforge.fm import get_client
from dexforge.scene.io import parse_scene_dict
from dexforge.tasks.checks import run_checks
from dexforge.tasks.refine import refine_scene
from dexforge.utils.quat import quat_rotate

_YAW = math.atan2(-0.42, -0.5) - math.pi
CLEAN = {"robot": {"name": "ur10e_shadow"}, "objects": [
    {"name": "apple", "asset": "everyday/apple", "pos": [0.0, -0.2, 0.0]},
    {"name": "bowl", "asset": "everyday/bowl", "pos": [-0.05, -0.42, 0.0]},
    {"name": "cabinet", "asset": "articulated/cabinet", "pos": [0.0, 0.42, 0.0],
     "quat": [math.cos(_YAW / 2), 0, 0, math.sin(_YAW / 2)], "joint_state": {"door_hinge": 0.0}}]}
REQ = {"cabinet": "closed"}  # the task opens the cabinet


def _scene(**edits):
    d = {**CLEAN, "objects": [dict(o) for o in CLEAN["objects"]]}
    for name, fields in edits.items():
        next(o for o in d["objects"] if o["name"] == name).update(fields)
    return parse_scene_dict(d)


def test_clean_scene_passes():
    rep = run_checks(_scene(), joint_requirements=REQ)
    assert rep.passed, rep.text()
    assert {c.name for c in rep.checks} >= {"reach", "in_front", "hidden", "penetration", "support", "size",
                                            "scale_range", "upright", "joint_state", "stable"}


@pytest.mark.parametrize("edits,check,obj", [
    ({"apple": {"pos": [0.0, -0.2, -0.04]}}, "support", "apple"),                       # sunk in the table
    ({"bowl": {"pos": [1.5, 0.0, 0.0]}}, "reach", "bowl"),                              # 2 m away
    ({"bowl": {"quat": [0.0, 1.0, 0.0, 0.0], "pos": [-0.05, -0.42, 0.06]}}, "upright", "bowl"),  # upside down
    ({"apple": {"scale": 5.0, "pos": [0.0, -0.15, 0.0]}}, "size", "apple"),             # five times too large
    ({"cabinet": {"joint_state": {"door_hinge": 1.4}}}, "joint_state", "cabinet"),      # door open, task opens it
])
def test_critic_finds_and_loop_repairs(edits, check, obj):
    cfg = _scene(**edits)
    before = run_checks(cfg, joint_requirements=REQ)
    assert any(c.name == check and c.object == obj for c in before.failures), before.text()
    res = refine_scene(get_client("heuristic"), cfg, task_description="open the cabinet", joint_requirements=REQ,
                       max_rounds=3)
    assert not res.passed_before and res.passed_after, res.rounds[-1]["failed"]
    assert res.rounds[0]["directives"], "the critic must emit directives for a failing scene"
    final = res.config.object(obj)
    if check == "size":
        assert 0.6 <= final.scale <= 1.6
        assert any(d["op"] == "scale" and d["object"] == "apple" for d in res.rounds[0]["directives"])
    if check == "upright":
        z = quat_rotate(np.asarray(final.quat), np.array([0.0, 0.0, 1.0]))
        assert z[2] > math.cos(math.radians(15))
    if check == "reach":
        assert math.dist(final.pos[:2], (-0.5, 0.0)) <= 0.8
    if check == "support":
        assert final.pos[2] == pytest.approx(0.0, abs=0.005)
    if check == "joint_state":
        assert final.joint_state["door_hinge"] == pytest.approx(0.0)
    # the final round's checks are recorded with numbers
    last = res.rounds[-1]
    assert last["passed"] and all("value" in c and "passed" in c for c in last["checks"])


def test_interpenetrating_objects_are_separated():
    cfg = _scene(apple={"pos": [-0.05, -0.40, 0.0]})  # apple inside the bowl's wall
    rep = run_checks(cfg, joint_requirements=REQ)
    assert any(c.name == "penetration" for c in rep.failures)
    res = refine_scene(get_client("heuristic"), cfg, task_description="open the cabinet", joint_requirements=REQ)
    assert res.passed_after
