"""Object library: every registered object builds, compiles, rests, scales and exposes its metadata."""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pytest

from dexforge.assets.objects import OBJECTS, BuildRequest
from dexforge.assets.objects._spec import collision_geom_ids, world_aabb
from dexforge.assets.objects.functional import PRESS_FORCE, activated, activation_level, is_activated
from dexforge.assets.objects.meshgen import lathe, signed_volume, tube
from dexforge.errors import AssetError

ALL = OBJECTS.names()
TIMESTEP = 1 / 120  # the scene default (sim_hz 120)
P = "obj/"


@pytest.fixture(scope="module")
def mesh_env(tmp_path_factory):
    """An icosphere OBJ (offset from the origin) and a box STL for the ``mesh`` asset."""
    import trimesh

    d = tmp_path_factory.mktemp("meshes")
    ico = trimesh.creation.icosphere(subdivisions=2, radius=0.04)
    ico.apply_translation([0.3, -0.2, 0.5])
    ico.export(d / "ball.obj")
    box = trimesh.creation.box(extents=[0.05, 0.08, 0.03])
    box.export(d / "box.stl")
    return d


def _req(name: str, mesh_env, scale: float = 1.0) -> BuildRequest:
    return BuildRequest(scale=scale, mesh=str(mesh_env / "ball.obj") if name == "mesh" else None)


def _world(name: str, req: BuildRequest, *, fixed: bool | None = None):
    """Floor + the object attached under ``obj/`` (free joint unless fixed), like the scene builder."""
    asset = OBJECTS.get(name)
    info = asset.resolved_info(req)
    w = mujoco.MjSpec()
    w.option.timestep = TIMESTEP
    w.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    w.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3, 3, 0.1])
    frame = w.worldbody.add_frame(pos=[0, 0, 0.001])
    w.attach(asset.build(req), prefix=P, frame=frame)
    is_fixed = info.fixed_base if fixed is None else fixed
    if not is_fixed:
        w.body(f"{P}root").add_freejoint(name=f"{P}free")
    m = w.compile()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    return m, d, info


def _object_geoms(m, collision_only=False):
    ids = collision_geom_ids(m) if collision_only else np.arange(m.ngeom)
    return np.array([g for g in ids if m.geom_bodyid[g] != 0])


# ------------------------------------------------------------------------------------------ registry


def test_library_contents():
    everyday = [n for n in ALL if n.startswith("everyday/")]
    assert len(everyday) >= 20
    for n in ("apple", "orange", "tennis_ball", "bowl", "plate", "mug", "cup", "bottle", "can", "pen", "marker",
              "book", "hammer", "sponge", "banana", "block"):
        assert f"everyday/{n}" in OBJECTS
    for n in ("articulated/cabinet", "articulated/drawer", "articulated/microwave", "articulated/laptop",
              "kitchen/microwave", "kitchen/hinge_cabinet", "kitchen/slide_cabinet", "kitchen/oven",
              "kitchen/kettle", "functional/spray_bottle", "functional/hot_glue_gun", "functional/flashlight",
              "functional/air_duster", "functional/salt_grinder", "mesh"):
        assert n in OBJECTS


@pytest.mark.parametrize("name", ALL)
def test_spec_contract(name, mesh_env):
    asset = OBJECTS.get(name)
    spec = asset.build(_req(name, mesh_env))
    top = list(spec.worldbody.bodies)
    assert [b.name for b in top] == ["root"]
    joints = spec.joints
    assert all(j.type != mujoco.mjtJoint.mjJNT_FREE for j in joints), "builders must not add a free joint"
    info = asset.resolved_info(_req(name, mesh_env))
    assert sorted(j.name for j in joints) == sorted(j.name for j in info.joints)
    site_names = {s.name for s in spec.sites}
    for role, site_name in info.sites.items():
        assert site_name in site_names, f"{name}: site {role}={site_name} missing"
    for j in info.joints:
        assert j.handle and spec.body(j.handle) is not None, f"{name}: joint {j.name} needs a handle body"
        assert j.range[0] <= j.closed <= j.range[1]
    if info.activation is not None:
        assert info.activation.joint in {j.name for j in info.joints}
        assert set(info.sites) >= {"activation", "actuation_dir", "effector", "functional_axis"}


@pytest.mark.parametrize("name", ALL)
def test_prompt_dict(name, mesh_env):
    info = OBJECTS.get(name).resolved_info(_req(name, mesh_env))
    d = json.loads(json.dumps(info.as_prompt_dict()))
    assert d["id"] == name and len(d["size_m"]) == 3 and d["mass_kg"] > 0
    assert info.description and info.tags
    assert info.mass > 0 and all(s > 0 for s in info.size)
    if info.container or info.upright:
        assert not info.fixed_base or info.container


# ------------------------------------------------------------------------------------------- physics


@pytest.mark.parametrize("name", ALL)
def test_builds_steps_and_rests(name, mesh_env):
    m, d, info = _world(name, _req(name, mesh_env))
    assert abs(m.body_subtreemass[m.body(f"{P}root").id] - info.mass) <= 0.02 * info.mass + 1e-6
    geoms = _object_geoms(m, collision_only=True)
    assert len(geoms) <= 24, f"{name}: {len(geoms)} collision geoms"
    for _ in range(100):
        mujoco.mj_step(m, d)
    assert np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))
    lo, hi = world_aabb(m, d, geoms)
    assert -0.004 <= lo[2] <= 0.004, f"{name}: bottom at {lo[2] * 1000:.1f} mm (sank or floats)"
    if not info.fixed_base:
        root = m.body(f"{P}root").id
        assert np.linalg.norm(d.xpos[root][:2]) < 0.03, f"{name}: slid/rolled away"
        assert np.linalg.norm(d.cvel[root]) < 0.2, f"{name}: still moving"
        if info.upright:
            assert d.xmat[root].reshape(3, 3)[2, 2] > 0.98, f"{name}: tipped over"


@pytest.mark.parametrize("name", ALL)
def test_size_and_scale(name, mesh_env):
    m1, d1, info1 = _world(name, _req(name, mesh_env), fixed=True)
    lo, hi = world_aabb(m1, d1, _object_geoms(m1))
    ext = hi - lo
    np.testing.assert_allclose(ext, info1.size, rtol=0.15, atol=0.003, err_msg=f"{name}: info.size vs geometry")
    m2, d2, info2 = _world(name, _req(name, mesh_env, scale=2.0), fixed=True)
    lo2, hi2 = world_aabb(m2, d2, _object_geoms(m2))
    np.testing.assert_allclose(hi2 - lo2, 2 * ext, rtol=0.01, atol=1e-4)
    np.testing.assert_allclose(info2.size, 2 * np.asarray(info1.size), rtol=1e-6)
    mass1 = m1.body_subtreemass[m1.body(f"{P}root").id]
    mass2 = m2.body_subtreemass[m2.body(f"{P}root").id]
    assert mass2 == pytest.approx(8 * mass1, rel=0.02)
    assert info2.mass == pytest.approx(8 * info1.mass, rel=1e-6)


def test_bad_scale_is_an_error():
    from dexforge.errors import ConfigError

    with pytest.raises(ConfigError, match="scale"):
        OBJECTS.get("everyday/apple").build(BuildRequest(scale=-1.0))


def test_containers_are_hollow():
    """A small ball dropped into each open container comes to rest below the container's rim."""
    for name in ("everyday/bowl", "everyday/mug", "everyday/cup"):
        info = OBJECTS.get(name).info
        w = mujoco.MjSpec()
        w.option.timestep = TIMESTEP
        w.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[2, 2, 0.1])
        w.attach(OBJECTS.get(name).build(BuildRequest()), prefix=P, frame=w.worldbody.add_frame())
        ball = w.worldbody.add_body(name="ball", pos=[0, 0, info.size[2] + 0.03])
        ball.add_freejoint()
        ball.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.012, 0, 0], density=500)
        m = w.compile()
        d = mujoco.MjData(m)
        for _ in range(150):
            mujoco.mj_step(m, d)
        z = d.xpos[m.body("ball").id][2]
        assert z < info.size[2] * 0.6, f"{name}: ball rests at {z:.3f} m, the inside is not hollow"


# --------------------------------------------------------------------------------------- articulated

ARTICULATED = [n for n in ALL if OBJECTS.get(n).info.joints and OBJECTS.get(n).info.fixed_base]


@pytest.mark.parametrize("name", ARTICULATED)
def test_articulated_joints_move_within_limits(name):
    m, d, info = _world(name, BuildRequest())
    assert info.fixed_base and m.nq == len(info.joints)
    for j in info.joints:
        jid = m.joint(f"{P}{j.name}").id
        np.testing.assert_allclose(m.jnt_range[jid], j.range, atol=1e-9)
        assert m.jnt_limited[jid] and m.dof_damping[m.jnt_dofadr[jid]] > 0
        assert m.body(f"{P}{j.handle}").id > 0
        span = j.range[1] - j.range[0]
        sign = 1.0 if j.range[1] - j.closed >= j.closed - j.range[0] else -1.0
        adr, dof = m.jnt_qposadr[jid], m.jnt_dofadr[jid]
        start = d.qpos[adr]
        hid = m.body(f"{P}{j.handle}").id
        x0, r0 = d.xpos[hid].copy(), d.xmat[hid].copy()
        effort = 1.5 * m.dof_frictionloss[dof] + (20.0 if j.type == "slide" else 1.0)  # N or N m
        for _ in range(120):  # push the joint firmly towards "open"
            d.qfrc_applied[dof] = sign * effort
            mujoco.mj_step(m, d)
        q = d.qpos[adr]
        assert abs(q - start) > 0.3 * span, f"{name}/{j.name}: did not open"
        assert j.range[0] - 0.05 * span <= q <= j.range[1] + 0.05 * span, f"{name}/{j.name}: left its limits"
        moved = np.linalg.norm(d.xpos[hid] - x0) > 0.02 or np.linalg.norm(d.xmat[hid] - r0) > 0.3
        assert moved, "the handle moves with its joint"
        d.qfrc_applied[:] = 0
        mujoco.mj_resetData(m, d)


def test_cabinet_door_stays_put_without_force():
    m, d, info = _world("articulated/cabinet", BuildRequest())
    adr = m.jnt_qposadr[m.joint(f"{P}door_hinge").id]
    d.qpos[adr] = 1.0
    for _ in range(120):
        mujoco.mj_step(m, d)
    assert d.qpos[adr] == pytest.approx(1.0, abs=0.05)


# ---------------------------------------------------------------------------------------- functional

FUNCTIONAL = [n for n in ALL if OBJECTS.get(n).info.activation is not None]


def test_activation_pure_function():
    from dexforge.assets.objects.base import Activation

    act = Activation("trigger", threshold=0.2, rest=0.05)
    assert not activated(0.05, act) and not activated(0.2, act)
    assert activated(0.25, act) and activated(-0.15, act)
    assert activation_level(0.15, act) == pytest.approx(0.5)


@pytest.mark.parametrize("name", FUNCTIONAL)
def test_functional_activation(name):
    assert len(FUNCTIONAL) >= 5
    # rests un-activated as a free object on the floor
    m, d, info = _world(name, BuildRequest())
    for _ in range(100):
        mujoco.mj_step(m, d)
    assert not is_activated(m, d, P, info)
    act = info.activation
    jid = m.joint(f"{P}{act.joint}").id
    adr = m.jnt_qposadr[jid]
    lo, hi = m.jnt_range[jid]
    assert m.jnt_stiffness[jid] > 0 and lo <= act.rest <= hi
    assert abs(lo - act.rest) < act.threshold <= abs(hi - act.rest)
    # driving the joint past the threshold reads as activated
    d.qpos[adr] = act.rest + (hi - act.rest) * 0.95
    mujoco.mj_forward(m, d)
    assert is_activated(m, d, P, info)
    # pressing at the activation site along the actuation direction activates; releasing springs back
    m, d, info = _world(name, BuildRequest(), fixed=True)
    jid = m.joint(f"{P}{act.joint}").id
    adr = m.jnt_qposadr[jid]
    sid, did = m.site(f"{P}{info.sites['activation']}").id, m.site(f"{P}{info.sites['actuation_dir']}").id
    assert m.site_bodyid[sid] == m.jnt_bodyid[jid], "the activation site sits on the moving part"
    for _ in range(60):
        d.qfrc_applied[:] = 0
        force = PRESS_FORCE * d.site_xmat[did].reshape(3, 3)[:, 2]
        mujoco.mj_applyFT(m, d, force, np.zeros(3), d.site_xpos[sid], m.site_bodyid[sid], d.qfrc_applied)
        mujoco.mj_step(m, d)
    assert is_activated(m, d, P, info)
    assert d.qpos[adr] <= hi + 0.25 * (hi - lo), "end stop holds"
    d.qfrc_applied[:] = 0
    for _ in range(90):
        mujoco.mj_step(m, d)
    assert not is_activated(m, d, P, info), "spring return"
    ax = d.site_xmat[m.site(f"{P}{info.sites['functional_axis']}").id].reshape(3, 3)[:, 2]
    assert np.linalg.norm(ax) == pytest.approx(1.0)


def test_is_activated_errors():
    m, d, info = _world("functional/flashlight", BuildRequest())
    with pytest.raises(AssetError, match="prefix"):
        is_activated(m, d, "wrong/", info)
    with pytest.raises(AssetError, match="not a functional object"):
        is_activated(m, d, P, OBJECTS.get("everyday/apple").info)


# ---------------------------------------------------------------------------------------- mesh import


def test_mesh_import_obj_stl_and_cache(mesh_env, monkeypatch):
    import coacd

    from dexforge.assets.objects import mesh_import

    for fname, ext in (("ball.obj", (0.08, 0.08, 0.08)), ("box.stl", (0.05, 0.08, 0.03))):
        path = mesh_env / fname
        req = BuildRequest(mesh=str(path))
        cp = mesh_import.cache_path(path)
        cp.unlink(missing_ok=True)
        m, d, info = _world("mesh", req, fixed=True)
        assert cp.is_file() and cp.parent == mesh_import.cache_dir()
        lo, hi = world_aabb(m, d, _object_geoms(m, collision_only=True))
        np.testing.assert_allclose(hi - lo, ext, rtol=0.05)
        np.testing.assert_allclose([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]], [0, 0, 0.001], atol=2e-3)
        assert info.size == pytest.approx(ext, rel=0.02)

        def boom(*a, **k):
            raise AssertionError("cache miss: coacd ran again")

        with monkeypatch.context() as mp:
            mp.setattr(coacd, "run_coacd", boom)
            _world("mesh", BuildRequest(mesh=str(path), scale=1.5), fixed=True)  # cache is scale-independent


def test_mesh_import_errors(mesh_env, tmp_path):
    build = OBJECTS.get("mesh").build
    with pytest.raises(AssetError, match="needs a mesh file"):
        build(BuildRequest())
    missing = tmp_path / "nope.obj"
    with pytest.raises(AssetError, match=str(missing)):
        build(BuildRequest(mesh=str(missing)))
    bad = tmp_path / "bad.xyz"
    bad.write_text("1 2 3")
    with pytest.raises(AssetError, match="unsupported format"):
        build(BuildRequest(mesh=str(bad)))
    junk = tmp_path / "junk.stl"
    junk.write_bytes(b"\x00garbage" * 3)
    with pytest.raises(AssetError, match="junk.stl"):
        build(BuildRequest(mesh=str(junk)))


# ------------------------------------------------------------------------------------- mesh generators


def test_lathe_cylinder_volume_and_watertight():
    import trimesh

    r, h, n = 0.03, 0.1, 48
    v, f = lathe(np.array([(0, 0), (r, 0), (r, h), (0, h)]), n)
    polygon_area = n / 2 * np.sin(2 * np.pi / n) * r**2
    assert signed_volume(v, f) == pytest.approx(polygon_area * h, rel=1e-9)
    assert trimesh.Trimesh(v, f, process=True).is_watertight
    with pytest.raises(ValueError):
        lathe(np.array([(0.01, 0), (r, 0), (0, h)]))


def test_tube_is_closed_and_outward():
    import trimesh

    path = np.stack([np.linspace(0, 0.2, 9), np.zeros(9), np.zeros(9)], 1)
    v, f = tube(path, 0.01, 24)
    assert signed_volume(v, f) == pytest.approx(np.pi * 0.01**2 * 0.2, rel=0.03)
    assert trimesh.Trimesh(v, f, process=True).is_watertight
