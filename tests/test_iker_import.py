"""Real-to-sim import: meshes the test writes, 4x4 poses -> a scene YAML with the objects placed."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dexforge.errors import ConfigError
from dexforge.scene.importer import import_objects, import_scene


def _write(tmp_path, T_part, static_plate=True):
    import trimesh

    trimesh.creation.box(extents=[0.2, 0.1, 0.05]).export(tmp_path / "part.obj")
    trimesh.creation.box(extents=[0.3, 0.3, 0.02]).export(tmp_path / "plate.obj")
    items = [{"name": "part", "mesh": "part.obj", "T_world_object": T_part, "static": False},
             {"name": "plate", "mesh": "plate.obj", "T_world_object": np.eye(4).tolist(), "static": static_plate}]
    p = tmp_path / "items.json"
    p.write_text(json.dumps(items))
    return p


def test_import_places_meshes_at_their_poses(tmp_path):
    from dexforge.scene import load_scene
    from dexforge.scene.builder import build_scene

    c, s = np.cos(0.5), np.sin(0.5)
    T = [[c, -s, 0, 0.1], [s, c, 0, 0.2], [0, 0, 1, 0.025], [0, 0, 0, 1]]
    out = import_scene(_write(tmp_path, T), tmp_path / "scene" / "imported.yaml")
    cfg = load_scene(out)
    part, plate = cfg.objects
    assert part.asset == "mesh" and not part.fixed and plate.fixed
    # the mesh's frame sits at (0.1, 0.2, 0.025); the object origin is its bottom centre: 2.5 cm lower
    assert np.allclose(part.pos, [0.1, 0.2, 0.0], atol=1e-6)
    assert np.allclose(part.quat, [np.cos(0.25), 0, 0, np.sin(0.25)], atol=1e-6)
    built = build_scene(cfg)
    d = built.make_data()
    b = built.objects["part"].body_id
    corner = d.xpos[b] + d.xmat[b].reshape(3, 3) @ np.array([0.1, 0.05, 0.05])
    want = np.array(T)[:3, :3] @ np.array([0.1, 0.05, 0.025]) + np.array(T)[:3, 3]
    assert np.allclose(corner, want, atol=1e-5)  # a box corner lands where the 4x4 pose puts it
    assert built.objects["plate"].free_qpos_adr is None


@pytest.mark.parametrize("T, field", [
    ([[1, 0, 0], [0, 1, 0], [0, 0, 1]], "[0].T_world_object"),
    ([[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], "[0].T_world_object"),
    ([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [1, 0, 0, 1]], "[0].T_world_object"),
])
def test_bad_pose_names_the_field(tmp_path, T, field):
    with pytest.raises(ConfigError, match=field.replace("[", r"\[").replace("]", r"\]")):
        import_objects(_write(tmp_path, T))


def test_missing_mesh_and_bad_json(tmp_path):
    p = tmp_path / "items.json"
    p.write_text(json.dumps([{"name": "x", "mesh": "nope.obj", "T_world_object": np.eye(4).tolist()}]))
    with pytest.raises(ConfigError, match=r"\[0\]\.mesh"):
        import_objects(p)
    p.write_text("[{")
    with pytest.raises(ConfigError, match="invalid JSON at line 1"):
        import_objects(p)
