"""CoDex semantic grounding: pinhole math, depth unprojection, tool choice, pixel -> 3D against the sites."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dexforge.errors import ConfigError
from dexforge.fm import get_client
from dexforge.goals.grounding import choose_tool, ground, parse_bracketed
from dexforge.recipes.codex_tasks import GROUNDING_VIEWS, HELD_OUT, TASKS, match_task, scene_dict
from dexforge.render.unproject import Camera, project, surface_normal, unproject


def _down_camera(w=64, h=48):
    # at (0, 0, 1) looking straight down: camera x = world x, camera y = world y, camera z = world +z
    return Camera(np.array([0.0, 0.0, 1.0]), np.eye(3), 60.0, w, h)


def test_project_unproject_golden_and_round_trip():
    cam = _down_camera()
    uv, d = project(cam, np.array([[0.0, 0.0, 0.0], [0.1, 0.05, 0.0]]))
    f = 24 / np.tan(np.radians(30))  # (H / 2) / tan(fovy / 2) = 41.569
    assert np.allclose(uv[0], [31.5, 23.5]) and np.allclose(d, [1.0, 1.0])
    assert np.allclose(uv[1], [31.5 + 0.1 * f, 23.5 - 0.05 * f])
    pts = np.random.default_rng(0).uniform(-0.2, 0.2, (20, 3))
    uv, d = project(cam, pts)
    assert np.allclose(unproject(cam, uv, d), pts, atol=1e-12)


def test_surface_normal_of_a_tilted_plane():
    cam = _down_camera(80, 60)
    n_true = np.array([0.3, 0.0, 1.0]) / np.linalg.norm([0.3, 0.0, 1.0])
    vv, uu = np.mgrid[0:60, 0:80]
    # plane n . p = n . (0, 0, 0): depth along each pixel ray
    rays = unproject(cam, np.stack([uu.ravel(), vv.ravel()], -1), np.ones(uu.size)) - cam.pos
    t = -(cam.pos @ n_true) / (rays @ n_true)
    depth = t.reshape(60, 80)  # depth = -z_cam = t (rays have unit depth)
    n = surface_normal(cam, depth, (40, 30), window=3)
    assert np.degrees(np.arccos(np.clip(n @ n_true, -1, 1))) < 0.5


def test_parse_bracketed():
    assert parse_bracketed("Sure: <The Trigger> ok") == "the trigger"
    with pytest.raises(ValueError, match="angle brackets"):
        parse_bracketed("the trigger")


@pytest.mark.parametrize("text,name", sorted(HELD_OUT.items()))
def test_held_out_phrasings_match_their_task(text, name):
    assert text != TASKS[name].instruction
    assert match_task(get_client("heuristic"), text).name == name


def test_unsupported_task_is_refused_not_substituted():
    c = get_client("heuristic")
    with pytest.raises(ConfigError, match="no library tool fits"):
        match_task(c, "open the cabinet door")
    with pytest.raises(ConfigError, match="spray_bottle"):
        match_task(c, "spray it")  # the tool is clear, the target is not


class _Scripted:
    """A fake model: answers from a list, records the feedback it was given."""

    def __init__(self, replies):
        self.replies, self.feedback = list(replies), []

    def ask(self, prompt_id, variables=None, **kw):
        self.feedback.append(kw.get("feedback"))
        from dexforge.fm import Reply

        return Reply(text=self.replies.pop(0))


def test_choose_tool_re_asks_on_an_unknown_object():
    tools = {"functional/flashlight": {"description": "a flashlight"}, "functional/air_duster": {}}
    fake = _Scripted(["<a hammer>", "<flashlight>"])
    assert choose_tool(fake, "light it", tools) == "functional/flashlight"
    assert "not one of the available objects" in fake.feedback[1]


@pytest.mark.parametrize("name", ["spray_plant", "illuminate_toy"])
def test_pixel_depth_3d_matches_the_annotated_sites(name):
    from dexforge.render.offscreen import RenderSettings, SceneRenderer
    from dexforge.scene.builder import build_scene
    from dexforge.scene.io import parse_scene_dict

    t = TASKS[name]
    b = build_scene(parse_scene_dict(scene_dict(t)))
    d = b.make_data()
    with SceneRenderer(b.model, RenderSettings(320, 240)) as r:
        g = ground(get_client("heuristic"), t.instruction, b, d, r, "tool", list(GROUNDING_VIEWS))
    assert g.tool == t.tool
    assert g.errors["activation_mm"] < 3.0 and g.errors["effect_mm"] < 3.0
    assert g.errors["direction_deg"] < 10.0
    # object frame: the activation point is the annotated site relative to the tool body
    obj = b.object("tool")
    site = d.site_xpos[obj.site_ids["activation"]] - d.xpos[obj.body_id]
    assert np.linalg.norm(g.p_act_obj - d.xmat[obj.body_id].reshape(3, 3).T @ site) < 3e-3
    json.dumps(g.as_dict())
