"""Scene config -> MuJoCo model (``mujoco.MjSpec`` attach), with the index metadata the sim layer needs.

The robot is attached under the prefix ``robot/``; every object under ``<object name>/``. Free objects get
a free joint ``<name>/free``. The initial state (robot home pose, object joint states) is stored as the
keyframe ``init`` and as :attr:`BuiltScene.init_qpos` / :attr:`BuiltScene.init_ctrl`.
"""

from __future__ import annotations

import mujoco
import numpy as np

from dexforge.assets.objects import OBJECTS, BuildRequest, ObjectInfo
from dexforge.assets.robots import ROBOTS, RobotInfo
from dexforge.assets.robots.base import CONTACT_GROUPS
from dexforge.errors import AssetError, ConfigError
from dexforge.scene.built import BuiltJoint, BuiltObject, BuiltRobot, BuiltScene
from dexforge.scene.config import CameraConfig, ObjectConfig, SceneConfig

ROBOT_PREFIX = "robot/"
__all__ = ["ROBOT_PREFIX", "BuiltJoint", "BuiltObject", "BuiltRobot", "BuiltScene", "build_scene", "camera_xyaxes"]

_INTEGRATORS = {
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
    "rk4": mujoco.mjtIntegrator.mjINT_RK4,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}
_CONES = {"pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL, "elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC}


# --------------------------------------------------------------------------------------------- helpers


def camera_xyaxes(pos, lookat) -> list[float]:
    """MuJoCo camera axes (x right, y up; the camera looks along -z) for a camera at pos looking at lookat."""
    pos = np.asarray(pos, dtype=float)
    fwd = np.asarray(lookat, dtype=float) - pos
    n = np.linalg.norm(fwd)
    if n < 1e-9:
        raise ConfigError("camera pos and lookat coincide", "cameras")
    fwd /= n
    up_ref = np.array([0.0, 0.0, 1.0])
    if abs(fwd @ up_ref) > 0.99:  # looking straight down/up: image up is world +x (forward)
        up_ref = np.array([1.0, 0.0, 0.0])
    right = np.cross(fwd, up_ref)
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    return [*right.tolist(), *up.tolist()]


def _apply_solver(spec: mujoco.MjSpec, solver: dict, timestep: float) -> None:
    opt = spec.option
    opt.timestep = timestep
    for key, value in solver.items():
        if key == "integrator":
            opt.integrator = _INTEGRATORS[str(value)]
        elif key == "cone":
            opt.cone = _CONES[str(value)]
        elif key == "timestep":
            continue  # the scene's sim_hz decides
        elif hasattr(opt, key):
            setattr(opt, key, value)
        else:
            raise AssetError(f"robot solver option '{key}' is not an MjOption field")


def _add_environment(spec: mujoco.MjSpec, cfg: SceneConfig) -> None:
    spec.visual.global_.offwidth = 1920
    spec.visual.global_.offheight = 1080
    spec.visual.quality.shadowsize = 2048
    spec.visual.headlight.ambient = [0.25, 0.25, 0.25]
    spec.visual.headlight.diffuse = [0.35, 0.35, 0.35]
    spec.add_texture(
        name="skybox",
        type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
        rgb1=[0.55, 0.65, 0.8],
        rgb2=[0.1, 0.12, 0.15],
        width=256,
        height=256,
    )
    spec.add_texture(
        name="grid",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        rgb1=[0.32, 0.34, 0.38],
        rgb2=[0.26, 0.28, 0.31],
        width=256,
        height=256,
    )
    floor_mat = spec.add_material(name="floor_mat", texrepeat=[8, 8], reflectance=0.05)
    floor_mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "grid"
    spec.add_material(name="table_mat", rgba=[0.62, 0.56, 0.5, 1.0])
    wb = spec.worldbody
    floor_z = cfg.table.floor_z if cfg.table.enabled else cfg.table.top_z
    wb.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[0, 0, 0.05],
        pos=[0, 0, floor_z],
        material="floor_mat",
    )
    wb.add_light(name="key_light", pos=[0.3, -0.3, 2.5], dir=[-0.1, 0.1, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
                 diffuse=[0.5, 0.5, 0.5], castshadow=1)
    wb.add_light(name="fill_light", pos=[-1.0, 1.0, 2.0], dir=[0.4, -0.4, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
                 diffuse=[0.25, 0.25, 0.25], castshadow=0)
    if cfg.table.enabled:
        t = cfg.table
        cx, cy = t.center
        hx, hy = t.size[0] / 2, t.size[1] / 2
        table = wb.add_body(name="table", pos=[cx, cy, t.top_z])
        table.add_geom(
            name="table_top",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[hx, hy, t.thickness / 2],
            pos=[0, 0, -t.thickness / 2],
            material="table_mat",
            friction=[1.0, 0.005, 0.0001],
        )
        leg_h = max(t.height - t.thickness, 1e-3)
        for i, (sx, sy) in enumerate([(1, 1), (1, -1), (-1, 1), (-1, -1)]):
            table.add_geom(
                name=f"table_leg{i}",
                type=mujoco.mjtGeom.mjGEOM_BOX,
                size=[0.03, 0.03, leg_h / 2],
                pos=[sx * (hx - 0.05), sy * (hy - 0.05), -t.thickness - leg_h / 2],
                material="table_mat",
                contype=0,
                conaffinity=0,
            )


def _add_cameras(spec: mujoco.MjSpec, cams: list[CameraConfig]) -> None:
    for cam in cams:
        spec.worldbody.add_camera(
            name=cam.name,
            pos=list(cam.pos),
            xyaxes=camera_xyaxes(cam.pos, cam.lookat),
            fovy=cam.fovy,
        )


def _bodies_with_prefix(model: mujoco.MjModel, prefix: str) -> np.ndarray:
    """Ids of every body whose name starts with ``prefix`` (attach prefixes every element)."""
    return np.array([b for b in range(model.nbody) if model.body(b).name.startswith(prefix)], dtype=np.int64)


def _id(model: mujoco.MjModel, objtype, name: str, what: str) -> int:
    i = mujoco.mj_name2id(model, objtype, name)
    if i < 0:
        raise AssetError(f"{what} '{name}' not found in the compiled model")
    return int(i)


# ------------------------------------------------------------------------------------------------ build


def _attach_objects(spec: mujoco.MjSpec, cfg: SceneConfig) -> dict[str, ObjectInfo]:
    infos: dict[str, ObjectInfo] = {}
    for i, oc in enumerate(cfg.objects):
        asset = OBJECTS.get(oc.asset)
        req = BuildRequest(
            scale=oc.scale,
            size=tuple(oc.size) if oc.size is not None else None,
            mesh=oc.mesh,
            rgba=tuple(oc.rgba) if oc.rgba is not None else None,
        )
        try:
            info = asset.resolved_info(req)
            obj_spec = asset.build(req)
        except ConfigError as exc:
            raise ConfigError(str(exc).split(": ", 1)[-1], f"objects[{i}].{exc.path or 'asset'}") from None
        except AssetError as exc:
            raise ConfigError(str(exc), f"objects[{i}].asset") from None
        frame = spec.worldbody.add_frame(pos=list(oc.pos), quat=list(oc.quat))
        spec.attach(obj_spec, prefix=f"{oc.name}/", frame=frame)
        body = spec.body(f"{oc.name}/root")
        if body is None:
            raise AssetError(f"object asset '{oc.asset}' has no root body named 'root'")
        if not (oc.fixed or info.fixed_base):
            body.add_freejoint(name=f"{oc.name}/free")
        infos[oc.name] = info
    return infos


def _override_masses(spec: mujoco.MjSpec, model: mujoco.MjModel, cfg: SceneConfig) -> bool:
    changed = False
    for oc in cfg.objects:
        if oc.mass is None:
            continue
        bodies = _bodies_with_prefix(model, f"{oc.name}/")
        total = float(model.body_mass[bodies].sum())
        if total <= 0:
            continue
        r = oc.mass / total
        for b in bodies:
            sb = spec.body(model.body(b).name)
            sb.explicitinertial = True
            sb.mass = float(model.body_mass[b] * r)
            sb.inertia = (model.body_inertia[b] * r).tolist()
            sb.ipos = model.body_ipos[b].tolist()
            sb.iquat = model.body_iquat[b].tolist()
        changed = True
    return changed


def build_scene(cfg: SceneConfig) -> BuiltScene:
    """Compile a scene config into a model with index metadata. Errors name the config field."""
    robot_asset = ROBOTS.get(cfg.robot.name)
    rinfo = robot_asset.info
    spec = mujoco.MjSpec()
    spec.modelname = cfg.name
    spec.compiler.autolimits = True
    spec.compiler.degree = False
    _apply_solver(spec, dict(rinfo.solver), 1.0 / cfg.sim.sim_hz)
    _add_environment(spec, cfg)
    _add_cameras(spec, cfg.camera_configs())

    robot_spec = robot_asset.build()
    frame = spec.worldbody.add_frame(pos=list(cfg.robot.base_pos), quat=list(cfg.robot.base_quat))
    spec.attach(robot_spec, prefix=ROBOT_PREFIX, frame=frame)
    obj_infos = _attach_objects(spec, cfg)

    try:
        model = spec.compile()
        if _override_masses(spec, model, cfg):
            model = spec.compile()
    except ValueError as exc:
        raise AssetError(f"MuJoCo could not compile scene '{cfg.name}': {exc}") from None

    robot = _index_robot(model, rinfo, cfg)
    objects = {oc.name: _index_object(model, oc, obj_infos[oc.name], i) for i, oc in enumerate(cfg.objects)}

    init_qpos = model.qpos0.copy()
    init_qpos[robot.qpos_adr] = robot.home_qpos
    for jname, value in rinfo.home_qpos.items():  # passive (coupled) joints start at their home too
        if jname not in rinfo.joints:
            jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, ROBOT_PREFIX + jname)
            if jid >= 0:
                init_qpos[model.jnt_qposadr[jid]] = value
    for obj in objects.values():
        for jname, value in obj.config.joint_state.items():
            j = obj.joints[jname]
            init_qpos[j.qpos_adr] = float(np.clip(value, *j.range))
    init_ctrl = np.zeros(model.nu)
    init_ctrl[robot.actuator_ids] = np.clip(
        robot.home_qpos, model.actuator_ctrlrange[robot.actuator_ids, 0], model.actuator_ctrlrange[robot.actuator_ids, 1]
    )
    spec.add_key(name="init", qpos=init_qpos.tolist(), ctrl=init_ctrl.tolist())
    model = spec.compile()

    table_geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "table_top")
    return BuiltScene(
        config=cfg,
        spec=spec,
        model=model,
        robot=robot,
        objects=objects,
        cameras=[c.name for c in cfg.camera_configs()],
        frame_skip=cfg.sim.frame_skip,
        init_qpos=init_qpos,
        init_ctrl=init_ctrl,
        table_top_z=cfg.table.top_z,
        table_geom_id=int(table_geom) if table_geom >= 0 else None,
        floor_geom_id=_id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor", "geom"),
    )


def _index_robot(model: mujoco.MjModel, info: RobotInfo, cfg: SceneConfig) -> BuiltRobot:
    p = ROBOT_PREFIX
    J = mujoco.mjtObj
    joint_ids = np.array([_id(model, J.mjOBJ_JOINT, p + j, "robot joint") for j in info.joints], dtype=np.int64)
    act_ids = np.array([_id(model, J.mjOBJ_ACTUATOR, p + a, "robot actuator") for a in info.actuators], dtype=np.int64)
    qadr = model.jnt_qposadr[joint_ids].astype(np.int64)
    dadr = model.jnt_dofadr[joint_ids].astype(np.int64)
    rng = model.jnt_range[joint_ids].copy()
    limited = model.jnt_limited[joint_ids].astype(bool)
    rng[~limited] = [-np.inf, np.inf]

    home = np.array([info.home_qpos.get(j, 0.0) for j in info.joints], dtype=float)
    overrides = cfg.robot.init_qpos or {}
    for jname, value in overrides.items():
        if jname not in info.joints:
            raise ConfigError(f"unknown joint (robot '{info.id}' joints: {', '.join(info.joints)})", f"robot.init_qpos.{jname}")
        home[info.joints.index(jname)] = value
    home = np.clip(home, rng[:, 0], rng[:, 1])

    tips = np.array([_id(model, J.mjOBJ_SITE, p + s, "fingertip site") for s in info.fingertip_sites.values()], dtype=np.int64)
    palm = _id(model, J.mjOBJ_SITE, p + info.palm_site, "palm site")
    ee = _id(model, J.mjOBJ_SITE, p + info.ee_site, "ee site") if info.ee_site else palm

    body_ids = _bodies_with_prefix(model, p)
    geom_ids = np.flatnonzero(np.isin(model.geom_bodyid, body_ids)).astype(np.int64)
    contact: dict[str, np.ndarray] = {}
    for group in CONTACT_GROUPS:
        names = info.contact_bodies.get(group, ())
        bids = [_id(model, J.mjOBJ_BODY, p + b, "contact body") for b in names]
        contact[group] = np.flatnonzero(np.isin(model.geom_bodyid, bids)).astype(np.int64)
    group_index = {
        g: np.array([info.joints.index(j) for j in joints if j in info.joints], dtype=np.int64)
        for g, joints in info.joint_groups.items()
    }
    all_j = np.array([j for j in range(model.njnt) if model.joint(j).name.startswith(p)], dtype=np.int64)
    return BuiltRobot(
        info=info,
        prefix=p,
        joint_ids=joint_ids,
        qpos_adr=qadr,
        dof_adr=dadr,
        actuator_ids=act_ids,
        joint_range=rng,
        home_qpos=home,
        fingertip_site_ids=tips,
        palm_site_id=palm,
        ee_site_id=ee,
        contact_geoms=contact,
        geom_ids=geom_ids,
        body_ids=body_ids,
        group_index=group_index,
        all_qpos_adr=model.jnt_qposadr[all_j].astype(np.int64),
        all_dof_adr=model.jnt_dofadr[all_j].astype(np.int64),
    )


def _index_object(model: mujoco.MjModel, oc: ObjectConfig, info: ObjectInfo, i: int) -> BuiltObject:
    J = mujoco.mjtObj
    pre = f"{oc.name}/"
    body = _id(model, J.mjOBJ_BODY, pre + "root", "object body")
    bodies = _bodies_with_prefix(model, pre)
    geoms = np.flatnonzero(np.isin(model.geom_bodyid, bodies)).astype(np.int64)
    fq = fd = None
    fj = mujoco.mj_name2id(model, J.mjOBJ_JOINT, pre + "free")
    if fj >= 0:
        fq, fd = int(model.jnt_qposadr[fj]), int(model.jnt_dofadr[fj])
    joints: dict[str, BuiltJoint] = {}
    for ji in info.joints:
        jid = _id(model, J.mjOBJ_JOINT, pre + ji.name, f"joint of {oc.asset}")
        hb = mujoco.mj_name2id(model, J.mjOBJ_BODY, pre + ji.handle) if ji.handle else -1
        joints[ji.name] = BuiltJoint(
            name=ji.name,
            id=jid,
            qpos_adr=int(model.jnt_qposadr[jid]),
            dof_adr=int(model.jnt_dofadr[jid]),
            range=np.array(ji.range, dtype=float),
            handle_body_id=int(hb) if hb >= 0 else None,
        )
    activation = None
    if info.activation is not None:
        a = info.activation
        jid = mujoco.mj_name2id(model, J.mjOBJ_JOINT, pre + a.joint)
        if jid < 0:
            raise AssetError(f"activation joint '{a.joint}' of {oc.asset} not found")
        if a.joint not in joints:
            joints[a.joint] = BuiltJoint(
                name=a.joint,
                id=int(jid),
                qpos_adr=int(model.jnt_qposadr[jid]),
                dof_adr=int(model.jnt_dofadr[jid]),
                range=model.jnt_range[jid].copy(),
                handle_body_id=None,
            )
        activation = (int(model.jnt_qposadr[jid]), float(a.threshold), float(a.rest))
    for jname in oc.joint_state:
        if jname not in joints:
            known = ", ".join(joints) or "none"
            raise ConfigError(f"unknown joint of {oc.asset} (joints: {known})", f"objects[{i}].joint_state.{jname}")
    sites = {key: _id(model, J.mjOBJ_SITE, pre + s, f"site of {oc.asset}") for key, s in info.sites.items()}
    return BuiltObject(
        name=oc.name,
        config=oc,
        info=info,
        body_id=body,
        free_qpos_adr=fq,
        free_dof_adr=fd,
        geom_ids=geoms,
        body_ids=bodies,
        joints=joints,
        site_ids=sites,
        activation=activation,
    )
