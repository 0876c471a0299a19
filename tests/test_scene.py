"""Scene YAML: round-trip, validation errors naming field paths, building, rendering, CLI."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest
import yaml

from dexforge.errors import ConfigError
from dexforge.scene import dump_scene, load_scene, loads_scene
from dexforge.scene.builder import build_scene

ROBOT = "leap"  # floating hand: the cheapest robot to compile

BASE = f"""
name: unit
instruction: put the cube next to the ball
robot: {{name: {ROBOT}, base_pos: [-0.25, 0.0, 0.25]}}
objects:
  - {{name: cube, asset: primitive/box, size: [0.05, 0.05, 0.05], pos: [0.1, 0.0, 0.0]}}
  - {{name: ball, asset: primitive/sphere, size: [0.03], pos: [0.2, 0.15, 0.0], mass: 0.2}}
  - {{name: can, asset: primitive/cylinder, size: [0.033, 0.12], pos: [0.25, -0.15, 0.0], fixed: true}}
stages:
  - {{instruction: reach the cube, method: motion_planning, control_joint: arm,
      target: {{object: cube, offset: [0, 0, 0.12], approach: top}}, custom_key: 7}}
"""


def _mutate(path: str, value) -> str:
    data = yaml.safe_load(BASE)
    keys = path.split(".")
    node = data
    for k in keys[:-1]:
        node = node[int(k)] if k.isdigit() else node.setdefault(k, {})
    last = keys[-1]
    if last.isdigit():
        node[int(last)] = value
    else:
        node[last] = value
    return yaml.safe_dump(data)


def test_defaults_follow_the_contract():
    cfg = loads_scene("objects: []")
    assert cfg.robot.base_pos == (-0.5, 0.0, 0.0)
    assert cfg.table.size == (2.418, 1.209)
    assert (cfg.sim.sim_hz, cfg.sim.control_hz, cfg.sim.frame_skip) == (120, 20, 6)
    assert cfg.cameras == ["left_overhead", "right_overhead", "top_down"]


def test_yaml_round_trip_keeps_everything():
    cfg = loads_scene(BASE)
    again = loads_scene(dump_scene(cfg))
    assert again == cfg
    assert again.stages[0].model_extra["custom_key"] == 7  # unknown stage keys survive
    assert again.stages[0].target["object"] == "cube"


@pytest.mark.parametrize(
    "path,value,expected",
    [
        ("objects.2.scale", 0, "objects[2].scale: must be > 0"),
        ("objects.2.scale", -1.5, "objects[2].scale: must be > 0"),
        ("objects.0.asset", "everyday/not_a_thing", "objects[0].asset: unknown asset"),
        ("objects.1.pos", [0, 0], "objects[1].pos"),
        ("objects.1.quat", [0, 0, 0, 0], "objects[1].quat: quaternion must be non-zero"),
        ("objects.1.name", "bad name!", "objects[1].name"),
        ("objects.1.name", "cube", "objects[1].name: duplicate object name"),
        ("robot.name", "terminator", "robot.name: unknown robot"),
        ("sim.control_hz", 7, "must be a multiple of control_hz"),
        ("sim.sim_hz", 0, "sim.sim_hz: must be > 0"),
        ("table.size", [1.0, -1.0], "table.size: must be > 0"),
        ("objects.0.colour", "red", "objects[0].colour: unknown field"),
        ("stages.0.method", "teleport", "stages[0].method"),
        ("cameras", ["nope"], "cameras: unknown camera preset"),
    ],
)
def test_invalid_configs_name_the_field(path, value, expected):
    with pytest.raises(ConfigError) as exc:
        loads_scene(_mutate(path, value))
    assert expected in str(exc.value)


def test_yaml_syntax_error_names_the_line(tmp_path):
    f = tmp_path / "bad.yaml"
    f.write_text("name: x\nobjects:\n  - {name: a, asset: primitive/box\n  - oops: [\n")
    with pytest.raises(ConfigError) as exc:
        load_scene(f)
    msg = str(exc.value)
    assert "YAML syntax error" in msg and f"{f}:" in msg
    line = int(msg.split(f"{f}:")[1].split(":")[0])
    assert 3 <= line <= 5


def test_missing_mesh_is_named_by_its_resolved_path(tmp_path):
    f = tmp_path / "scene.yaml"
    f.write_text("objects:\n  - {name: thing, asset: mesh, mesh: meshes/thing.obj}\n")
    with pytest.raises(ConfigError) as exc:
        load_scene(f)
    assert "objects[0].mesh" in str(exc.value)
    assert str(tmp_path / "meshes" / "thing.obj") in str(exc.value)


def test_build_places_objects_and_robot():
    built = build_scene(loads_scene(BASE))
    m = built.model
    assert m.opt.timestep == pytest.approx(1 / 120)
    assert built.frame_skip == 6
    data = built.make_data()
    cube = built.objects["cube"]
    assert cube.free_qpos_adr is not None
    np.testing.assert_allclose(data.qpos[cube.free_qpos_adr : cube.free_qpos_adr + 3], [0.1, 0.0, 0.0])
    assert built.objects["can"].free_qpos_adr is None  # fixed
    # mass override
    assert m.body_subtreemass[built.objects["ball"].body_id] == pytest.approx(0.2)
    # robot at its home pose, actuators targeting it
    np.testing.assert_allclose(data.qpos[built.robot.qpos_adr], built.robot.home_qpos)
    np.testing.assert_allclose(data.ctrl[built.robot.actuator_ids], built.robot.home_qpos, atol=1e-9)
    # robot contact geoms exist for the groups the hand has
    assert len(built.robot.contact_geoms["th"]) > 0 and len(built.robot.contact_geoms["palm"]) > 0
    # the keyframe reproduces the initial state
    d2 = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d2, m.key("init").id)
    np.testing.assert_allclose(d2.qpos, built.init_qpos)


def test_objects_rest_on_the_table_after_settling():
    built = build_scene(loads_scene(BASE))
    data = built.make_data()
    for _ in range(240):
        mujoco.mj_step(built.model, data)
    assert np.all(np.isfinite(data.qpos))
    for name in ("cube", "ball"):
        adr = built.objects[name].free_qpos_adr
        assert abs(data.qpos[adr + 2] - built.table_top_z) < 0.005, name


def test_init_qpos_override_and_unknown_joint():
    built = build_scene(loads_scene(BASE))
    joint = built.robot.info.joints[-1]
    lo, hi = built.robot.joint_range[-1]
    value = float(lo + 0.25 * (hi - lo))
    cfg = loads_scene(_mutate("robot.init_qpos", {joint: value}))
    np.testing.assert_allclose(build_scene(cfg).robot.home_qpos[-1], value)
    with pytest.raises(ConfigError) as exc:
        build_scene(loads_scene(_mutate("robot.init_qpos", {"no_such_joint": 0.1})))
    assert "robot.init_qpos.no_such_joint" in str(exc.value)


def test_export_xml_recompiles():
    built = build_scene(loads_scene(BASE))
    xml = built.to_xml()
    model = mujoco.MjModel.from_xml_string(xml)
    assert model.nq == built.model.nq and model.nu == built.model.nu


def test_renders_are_non_blank_and_views_differ(tmp_path):
    from dexforge.render.multiview import render_scene_views

    cfg = loads_scene(BASE)
    paths = render_scene_views(cfg, tmp_path, width=160, height=120, depth=True, segmentation=True)
    import imageio.v3 as iio

    imgs = {k: iio.imread(paths[k]) for k in ("left_overhead", "right_overhead", "top_down")}
    for k, im in imgs.items():
        assert im.shape == (120, 160, 3), k
        assert im.std() > 5, f"{k} looks blank"
    assert np.abs(imgs["left_overhead"].astype(int) - imgs["right_overhead"]).mean() > 3
    assert np.abs(imgs["left_overhead"].astype(int) - imgs["top_down"]).mean() > 3
    assert (tmp_path / "top_down_depth.png").exists() and (tmp_path / "top_down_seg.png").exists()


def test_segmentation_sees_the_objects():
    from dexforge.render import RenderSettings, SceneRenderer

    built = build_scene(loads_scene(BASE))
    data = built.make_data()
    with SceneRenderer(built.model, RenderSettings(160, 120)) as r:
        seg = r.segmentation(data, "top_down")
        depth = r.depth(data, "top_down")
    assert seg.shape == (120, 160) and depth.shape == (120, 160)
    seen = set(np.unique(seg).tolist())
    assert set(built.objects["cube"].geom_ids.tolist()) & seen
    assert built.table_geom_id in seen
    assert np.isfinite(depth).all() and depth.min() > 0.5  # camera is 1.5 m above the table


def test_video_writers(tmp_path):
    from dexforge.render import write_video

    frames = np.random.default_rng(0).integers(0, 255, size=(6, 48, 64, 3), dtype=np.uint8)
    for suffix in (".gif", ".mp4"):
        p = write_video(tmp_path / f"v{suffix}", frames, fps=10)
        assert p.stat().st_size > 100


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "dexforge.cli", *args], capture_output=True, text=True, cwd=cwd)


def test_cli_validate_render_export(tmp_path):
    good = tmp_path / "good.yaml"
    good.write_text(BASE)
    bad = tmp_path / "bad.yaml"
    bad.write_text(_mutate("objects.2.scale", -1))
    r = _cli("scene", "validate", str(good))
    assert r.returncode == 0, r.stderr
    r = _cli("scene", "validate", str(bad))
    assert r.returncode == 1
    assert "objects[2].scale" in r.stderr and "Traceback" not in r.stderr
    out = tmp_path / "renders"
    r = _cli("scene", "render", str(good), "--out", str(out), "--width", "160", "--height", "120")
    assert r.returncode == 0, r.stderr
    assert {p.name for p in out.glob("*.png")} == {"left_overhead.png", "right_overhead.png", "top_down.png"}
    xml = tmp_path / "model.xml"
    r = _cli("scene", "export", str(good), "--out", str(xml))
    assert r.returncode == 0, r.stderr
    assert Path(xml).read_text().startswith("<mujoco")


def test_scene_schema_doc_is_current():
    from dexforge.scene.schema_doc import render_markdown

    doc = Path(__file__).resolve().parents[1] / "docs" / "scene_yaml.md"
    assert doc.read_text() == render_markdown(), "run: python -m dexforge.scene.schema_doc docs/scene_yaml.md"
