"""MuJoCo Warp backend (``BatchSim(backend="warp")``) against the C backend, on Warp's CPU device.

Both backends step the same worlds with the same actions; Warp computes in float32, the C backend in
float64, so trajectories agree to float32 rounding until contacts start and then drift by the solver's
sensitivity. Tolerances are 5-25x the largest error measured on this machine (the measured values are in
``docs/sim_warp.md``). The first run on a machine compiles Warp's kernels into ``~/.cache/warp`` (minutes on a
2-core CPU); later runs load them.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

pytest.importorskip("mujoco_warp", reason="the warp extra is missing: pip install 'dexforge[warp]'")

from dexforge.scene.config import ObjectConfig, RandomizationConfig, SceneConfig  # noqa: E402
from dexforge.sim.batch import BatchSim  # noqa: E402
from dexforge.sim.control import ControlSpec  # noqa: E402
from dexforge.sim.warp_backend import WarpBatch, WarpCapacityError, WarpUnsupportedError  # noqa: E402

N = 2
DOOR_STEPS = 100
"""Control steps (500 physics steps at frame skip 5); the hand reaches the door after about 30."""
CUBE_STEPS = 50
"""Control steps (300 physics steps at 120 Hz / 20 Hz): the cube drops 1 cm and settles; the hand moves; world 0
is reset (new draws) 10 steps before the end."""


DOOR_RANDOM = RandomizationConfig(mass={"low": 0.5, "high": 2.0}, friction={"low": 0.8, "high": 1.2})
"""Per-world door mass and friction (model fields: Warp's batched model arrays)."""
CUBE_RANDOM = RandomizationConfig(object_pos=0.02, object_yaw=0.3, mass={"low": 0.5, "high": 2.0})


def _door(backend: str) -> BatchSim:
    control = ControlSpec(mode="both", action_type="delta")
    return BatchSim.adroit_door(N, nthread=1, control=control, randomization=DOOR_RANDOM, backend=backend)


def _cube(backend: str) -> BatchSim:
    cfg = SceneConfig(
        name="warp_parity_cube",
        robot={"name": "franka_leap"},
        objects=[ObjectConfig(name="cube", asset="primitive/box", size=[0.05, 0.05, 0.05], pos=(0.0, 0.0, 0.01))],
        randomization=CUBE_RANDOM,
    )
    return BatchSim.from_scene(cfg, N, nthread=1, control=ControlSpec(mode="hand", action_type="delta"), backend=backend)


def _errors(c: BatchSim, w: BatchSim) -> dict[str, float]:
    """Largest |C - Warp| of what reward code reads, over worlds."""
    obj = c.object_names[0]
    err = {
        "robot_qpos": np.abs(c.robot_qpos - w.robot_qpos).max(),
        "fingertip_pos": np.abs(c.fingertip_pos - w.fingertip_pos).max(),
        "palm_quat": np.abs(c.palm_quat - w.palm_quat).max(),
        "object_pos": np.abs(c.object_pos(obj) - w.object_pos(obj)).max(),
        "object_quat": np.abs(c.object_quat(obj) - w.object_quat(obj)).max(),
        "contact_force": np.abs(c.contact_forces(obj).sum(1) - w.contact_forces(obj).sum(1)).max(),
    }
    for j in c.joint_names(obj):
        err[f"joint/{j}"] = np.abs(c.joint_qpos(obj, j) - w.joint_qpos(obj, j)).max()
    return {k: float(v) for k, v in err.items()}


def run_pair(c: BatchSim, w: BatchSim, actions: np.ndarray, switch: dict[int, str] | None = None,
             resets: dict[int, list[int]] | None = None) -> list[dict]:
    """Step both with ``actions`` [T, N, A]; ``switch``: step -> control mode set before that step;
    ``resets``: step -> worlds reset (with fresh randomization draws) before that step."""
    out = []
    for t, a in enumerate(actions):
        if switch and t in switch:
            c.set_control_mode(switch[t])
            w.set_control_mode(switch[t])
        if resets and t in resets:
            c.reset(resets[t])
            w.reset(resets[t])
        c.step(a[:, : c.action_dim])
        w.step(a[:, : w.action_dim])
        e = _errors(c, w)
        e["contact_c"] = float(c.contact_forces(c.object_names[0]).sum(1).max())
        e["contact_w"] = float(w.contact_forces(w.object_names[0]).sum(1).max())
        out.append(e)
    return out


@pytest.fixture(scope="module")
def door_run():
    c, w = _door("cpu"), _door("warp")
    start = w.get_state()
    actions = 0.3 * np.random.default_rng(0).uniform(-1, 1, (DOOR_STEPS, N, c.action_dim))  # [T, N, A]
    return c, w, start, actions, run_pair(c, w, actions)


def test_door_trajectory_matches_c_backend(door_run):
    c, w, _, _, errs = door_run
    assert w.device == "warp:cpu" and c.device == "cpu-threads"
    for field in ("body_mass", "geom_friction"):  # per-world parameters: the same draws on both backends
        assert np.array_equal(c.batch.expand(field), w.batch.expand(field))
        dev = getattr(w.batch.m, field).numpy().reshape(w.batch.expand(field).shape)  # Warp's batched array
        assert np.allclose(dev, w.batch.expand(field), rtol=1e-6)
    door = c.layout.objects["door"].body_ids
    assert not np.allclose(w.batch.expand("body_mass")[0, door], w.batch.expand("body_mass")[1, door])
    first = next(t for t, e in enumerate(errs) if e["contact_c"] > 0.0 or e["contact_w"] > 0.0)
    assert first >= 25  # the hand reaches the door after about 30 control steps
    for e in errs[:first]:  # before contact: float32 rounding only
        assert e["robot_qpos"] < 1e-4 and e["fingertip_pos"] < 1e-4 and e["palm_quat"] < 1e-4
    worst = {k: max(e[k] for e in errs) for k in errs[0]}
    assert worst["contact_c"] > 10.0 and worst["contact_w"] > 10.0  # the hand does push on the door
    assert worst["robot_qpos"] < 0.03  # rad
    assert worst["fingertip_pos"] < 0.005  # m
    assert worst["joint/hinge"] < 2e-3 and worst["joint/latch"] < 2e-3  # rad
    touching = [e for e in errs if e["contact_c"] > 0.0]
    mean_err = np.mean([e["contact_force"] for e in touching])
    assert mean_err < 0.05 * np.mean([e["contact_c"] for e in touching])  # N; single impact steps differ more
    assert np.allclose(c.time, w.time, atol=1e-4)  # Warp's time is float32


def test_warp_state_roundtrip_is_deterministic(door_run):
    c, w, start, actions, _ = door_run
    w.set_state(start)
    first = []
    for a in actions[:5]:
        w.step(a)
        first.append(w.robot_qpos.copy())
    w.set_state(start)
    for a, q in zip(actions[:5], first, strict=True):
        w.step(a)
        assert np.array_equal(w.robot_qpos, q)
    d = w.world_data(1)  # a standalone MjData of one world, for rendering / planning
    assert np.allclose(d.qpos[w.layout.qpos_adr], w.robot_qpos[1])
    assert np.allclose(d.site_xpos[w.layout.palm_site_id], w.palm_pos[1], atol=1e-5)


def test_cube_trajectory_with_freezing_and_mode_switch_matches_c_backend():
    c, w = _cube("cpu"), _cube("warp")
    arm = c.layout.groups["arm"]
    q0 = w.robot_qpos[:, arm].copy()
    actions = 0.5 * np.random.default_rng(1).uniform(-1, 1, (CUBE_STEPS, N, c.layout.num_joints))
    errs = run_pair(c, w, actions, switch={CUBE_STEPS // 2: "both"}, resets={CUBE_STEPS - 10: [0]})
    half = CUBE_STEPS // 2
    assert w.episode_step.tolist() == [10, CUBE_STEPS]  # world 0 was reset 10 steps before the end
    frozen_drift = np.abs(w.robot_qpos[:, arm] - q0).max()
    assert frozen_drift > 1e-3  # the arm moved once the mode freed it...
    worst_frozen = max(e["robot_qpos"] for e in errs[:half])
    worst = {k: max(e[k] for e in errs) for k in errs[0]}
    assert worst_frozen < 2e-4
    assert worst["robot_qpos"] < 2e-4  # rad
    assert worst["object_pos"] < 2e-5  # m (drop, impact, rest on the table)
    assert worst["object_quat"] < 1e-4
    assert abs(c.object_pos("cube")[0, 0] - c.object_pos("cube")[1, 0]) > 1e-3  # worlds differ (pose noise)


def test_frozen_arm_holds_on_warp():
    w = _cube("warp")
    arm = w.layout.groups["arm"]
    q0 = w.robot_qpos[:, arm].copy()
    for _ in range(5):
        w.step(np.ones((N, w.action_dim)))
    assert np.abs(w.robot_qpos[:, arm] - q0).max() < 1e-3  # frozen by equalities + armature
    hand = w.free_joint_ids
    assert np.abs(w.robot_qpos[:, hand] - q0.mean()).max() > 0.0 and w.action_dim == len(hand) < w.layout.num_joints


_PGS = """<mujoco><option solver="PGS"/><worldbody><geom type="plane" size="1 1 .1"/>
<body pos="0 0 .1"><freejoint/><geom type="box" size=".05 .05 .05"/></body></worldbody></mujoco>"""


def test_unsupported_features_raise_naming_the_feature():
    model = mujoco.MjModel.from_xml_string(_PGS)
    with pytest.raises(WarpUnsupportedError, match="PGS solver") as exc:
        WarpBatch(model, 2, device="cpu")
    assert "opt.solver" in exc.value.feature and "--sim-backend cpu" in str(exc.value)
    model.opt.solver = int(mujoco.mjtSolver.mjSOL_NEWTON)
    b = WarpBatch(model, 2, device="cpu")
    with pytest.raises(WarpUnsupportedError, match="per-world 'geom_condim'"):
        b.expand("geom_condim")
    with pytest.raises(WarpUnsupportedError, match="subset of worlds"):
        b.step(ids=[0])
    assert b.expand("geom_friction").shape == (2, model.ngeom, 3)
    import mujoco_warp as mjw

    b.d.overflow.numpy()[1] = int(mjw.OverflowType.NEFC)  # what mujoco-warp sets when njmax is too small
    with pytest.raises(WarpCapacityError, match=r"overflow \(NEFC\) in 1 world\(s\), e.g. world 1"):
        b._check_overflow()
    b.d.overflow.numpy()[1] = int(mjw.OverflowType.ITERATIONS)  # a solver iteration limit is not an error
    b._check_overflow()


def test_unknown_backend_and_device_are_config_errors():
    from dexforge.errors import ConfigError

    with pytest.raises(ConfigError, match="unknown simulation backend 'jax'"):
        BatchSim.adroit_door(1, backend="jax")
    with pytest.raises(ConfigError, match="no Warp device 'cuda:7'"):
        WarpBatch(mujoco.MjModel.from_xml_string(_PGS.replace('solver="PGS"', "")), 1, device="cuda:7")


def test_ee_delta_control_and_scale_randomization_match_c_backend():
    cfg = SceneConfig(
        name="warp_parity_ee",
        robot={"name": "franka_leap"},
        objects=[ObjectConfig(name="cube", asset="primitive/box", size=[0.05, 0.05, 0.05], pos=(0.0, 0.0, 0.01))],
        randomization=RandomizationConfig(scale={"low": 0.7, "high": 1.3}, restitution={"low": 0.1, "high": 0.5},
                                          com=0.005),
    )
    control = ControlSpec(mode="both", action_type="ee_delta")
    c, w = (BatchSim.from_scene(cfg, N, nthread=1, control=control, backend=b) for b in ("cpu", "warp"))
    g = w.layout.objects["cube"].geom_ids
    size = w.batch.expand("geom_size")[:, g]  # [N, G, 3] per-world cube size
    assert np.array_equal(c.batch.expand("geom_size")[:, g], size) and not np.allclose(size[0], size[1])
    actions = np.random.default_rng(0).uniform(-1, 1, (8, N, c.action_dim))
    ee0 = w.ee_pose.copy()
    for a in actions:
        c.step(a)
        w.step(a)
    assert np.abs(w.ee_pose[:, :3] - ee0[:, :3]).max() > 0.01  # the IK moved the palm
    assert np.abs(c.ee_pose - w.ee_pose).max() < 1e-5 and np.abs(c.robot_qpos - w.robot_qpos).max() < 1e-5
    assert np.abs(c.object_pos("cube") - w.object_pos("cube")).max() < 1e-5  # differently sized cubes settle alike
    assert np.allclose(w.batch.get_model(1).geom_size[g], size[1])  # world_data's model carries world 1's size


def test_host_reset_follows_mj_reset_data_per_world_keyframes():
    xml = """<mujoco><worldbody><body><joint type="slide"/><geom size=".1"/></body></worldbody>
    <keyframe><key qpos="0.5" qvel="1"/></keyframe></mujoco>"""
    b = WarpBatch(mujoco.MjModel.from_xml_string(xml), 3, device="cpu")
    q, v = b.bind("qpos"), b.bind("qvel")  # live views of b.state
    b.reset(keyframe=[0, -1, 0])
    assert q.ravel().tolist() == [0.5, 0.0, 0.5] and v.ravel().tolist() == [1.0, 0.0, 1.0]
    b.reset(ids=[1], keyframe=0)
    assert q.ravel().tolist() == [0.5, 0.5, 0.5]
    b.reset()
    assert q.ravel().tolist() == [0.0, 0.0, 0.0]
    assert b.get_data(2).qpos[0] == 0.0 and b.state.shape == (3, mujoco.mj_stateSize(b.model, mujoco.mjtState.mjSTATE_INTEGRATION))
