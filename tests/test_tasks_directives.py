"""Directive grammar: parsing (tolerant forms, strict blocks, malformed lines) and numeric application."""

import math

import numpy as np
import pytest

from dexforge.scene.io import parse_scene_dict
from dexforge.tasks.directives import Directive, apply_directives, parse_directive, parse_directives
from dexforge.tasks.errors import DirectiveError
from dexforge.utils.quat import quat_rotate


@pytest.fixture
def cfg():
    return parse_scene_dict({"robot": {"name": "shadow"}, "objects": [
        {"name": "apple", "asset": "everyday/apple", "pos": [0.1, 0.2, 0.0], "scale": 1.5},
        {"name": "cabinet", "asset": "articulated/cabinet", "pos": [0.0, 0.4, 0.0]}]})


def test_parse_forms():
    assert parse_directive("apple scale 0.5") == Directive("apple", "scale", 0.5)
    assert parse_directive("- apple - move_x -0.3") == Directive("apple", "move_x", -0.3)
    assert parse_directive("2. bowl: rotate_y 90 deg") == Directive("bowl", "rotate_y", 90.0)
    assert parse_directive("`pen` move_z 0.02 m") == Directive("pen", "move_z", 0.02)
    assert parse_directive("cabinet close door_hinge") == Directive("cabinet", "close", None, "door_hinge")
    assert parse_directive("cabinet open") == Directive("cabinet", "open", None, None)


@pytest.mark.parametrize("line,reason", [
    ("apple enlarge 2", "unknown operation"),
    ("apple scale", "missing value"),
    ("apple scale big", "not a number"),
    ("apple scale -1", "must be > 0"),
    ("apple scale 50", "out of range"),
    ("apple move_x 7", "move too large"),
    ("apple rotate_z 720", "rotation too large"),
    ("scale 0.5", "not of the form"),
])
def test_malformed_rejected_with_reason(line, reason):
    with pytest.raises(DirectiveError) as ei:
        parse_directive(line, 3)
    assert reason in ei.value.reason
    assert ei.value.line == 3


def test_fenced_block_is_strict_and_prose_is_skipped():
    reply = "The apple scale looks wrong.\nIssues: apple too big\n```directives\napple scale 0.2\nbowl move_y 0.1\n```"
    assert [str(d) for d in parse_directives(reply)] == ["apple scale 0.2", "bowl move_y 0.1"]
    with pytest.raises(DirectiveError) as ei:
        parse_directives("```directives\napple scale 0.2\nplease shrink the bowl\n```")
    assert ei.value.line == 2
    assert parse_directives("analysis...\n```directives\nnone\n```") == []
    assert parse_directives("No obvious issues found.") == []
    # outside a block, a directive-shaped line with a bad value is still an error
    with pytest.raises(DirectiveError):
        parse_directives("apple scale 0")


def test_apply_numeric(cfg):
    new = apply_directives(cfg, parse_directives("```directives\napple scale 0.5\napple move_x -0.25\n"
                                                  "apple move_z 0.01\napple rotate_x 180\n```"))
    a = new.object("apple")
    assert a.scale == pytest.approx(0.75)  # multiplies the current 1.5
    assert a.pos == pytest.approx((-0.15, 0.2, 0.01))
    z = quat_rotate(np.asarray(a.quat), np.array([0.0, 0.0, 1.0]))
    assert z == pytest.approx([0.0, 0.0, -1.0], abs=1e-9)  # upside down
    assert cfg.object("apple").scale == 1.5  # the input config is untouched


def test_rotations_compose_about_world_axes(cfg):
    new = apply_directives(cfg, [Directive("apple", "rotate_z", 90.0), Directive("apple", "rotate_x", 90.0)])
    x = quat_rotate(np.asarray(new.object("apple").quat), np.array([1.0, 0.0, 0.0]))
    # x -> +y by the z turn, then +y -> +z by the world x turn
    assert x == pytest.approx([0.0, 0.0, 1.0], abs=1e-9)


def test_apply_joint_ops_and_errors(cfg):
    opened = apply_directives(cfg, [Directive("cabinet", "open")])
    q = opened.object("cabinet").joint_state["door_hinge"]
    assert 0.5 * 2.0 <= q <= 2.0  # clearly open within the 0..2 rad range
    closed = apply_directives(opened, [Directive("cabinet", "close", None, "door_hinge")])
    assert closed.object("cabinet").joint_state["door_hinge"] == 0.0
    with pytest.raises(DirectiveError, match="no object named 'mug'"):
        apply_directives(cfg, [Directive("mug", "scale", 0.5)])
    with pytest.raises(DirectiveError, match="no joint 'lid'"):
        apply_directives(cfg, [Directive("cabinet", "open", None, "lid")])
    with pytest.raises(DirectiveError, match="has no articulated joints"):
        apply_directives(cfg, [Directive("apple", "close")])
    assert math.isfinite(q)
