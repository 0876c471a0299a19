"""Geometric and physical checks of a scene config in simulation (what the critic and refine.json use).

Every check yields :class:`Check` records with pass/fail and the numbers behind the verdict. The
thresholds follow GenDexHand's scene-analysis prompt: objects within 0.8 m of the robot base, in front of
it, not hidden behind large objects, sizes like their real-world references, scales within 0.3-2.0,
containers and bottles upright, no interpenetration, nothing floating, articulated joints in the state
the task needs.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import mujoco
import numpy as np

from dexforge.scene.config import SceneConfig
from dexforge.tasks import geometry as geo
from dexforge.tasks.references import SCALE_RANGE, SIZE_RATIO_RANGE, reference_size, size_ratio
from dexforge.utils.quat import quat_conj, quat_rotate

REACH_M = 0.8
"""Largest distance from the robot base to an object's interaction point."""
FRONT_MIN_M = 0.05
"""Smallest forward coordinate (robot base frame) of an object's centre."""
PENETRATION_TOL_M = 0.004
"""Contacts deeper than this count as interpenetration."""
SUPPORT_GAP_M = 0.01
"""Largest gap under an object that still counts as resting."""
UPRIGHT_TOL_DEG = 15.0
SETTLE_S = 0.5
SETTLE_DROP_M = 0.02
SETTLE_SLIDE_M = 0.03
JOINT_CLOSED_FRAC = 0.1
"""A joint is 'closed' within this fraction of its range from the closed value."""
JOINT_OPEN_FRAC = 0.5
"""A joint is 'open' at least this fraction of its range away from the closed value."""
HIDING_EXTENT_M = 0.25
"""Objects at least this large can hide others from the hand."""

CHECK_NAMES = ("scale_range", "size", "reach", "in_front", "hidden", "penetration", "support", "upright",
               "joint_state", "stable")


@dataclass
class Check:
    """One verdict."""

    name: str
    """One of :data:`CHECK_NAMES`."""
    object: str
    passed: bool
    value: float | None = None
    """The measured number (metres, degrees, ratio...)."""
    limit: str = ""
    """The accepted range, in words."""
    message: str = ""
    data: dict = field(default_factory=dict)
    """Extra numbers the critic needs (positions, boxes, partner object...)."""

    def to_dict(self) -> dict:
        d = asdict(self)
        if d["value"] is not None:
            d["value"] = round(float(d["value"]), 5)
        return d


@dataclass
class SceneReport:
    """All checks of one scene."""

    checks: list[Check]
    error: str | None = None
    """Set when the scene could not be built at all (every check then counts as failed)."""
    boxes: dict[str, list[float]] = field(default_factory=dict)
    """Object name -> world AABB [xmin, ymin, zmin, xmax, ymax, zmax] at the initial state."""

    @property
    def passed(self) -> bool:
        return self.error is None and all(c.passed for c in self.checks)

    @property
    def failures(self) -> list[Check]:
        return [c for c in self.checks if not c.passed]

    def summary(self) -> dict:
        return {
            "passed": self.passed,
            "num_checks": len(self.checks),
            "num_failed": len(self.failures),
            "failed": sorted({f"{c.name}:{c.object}" for c in self.failures}),
            "error": self.error,
        }

    def to_dict(self) -> dict:
        return {**self.summary(), "checks": [c.to_dict() for c in self.checks], "boxes": self.boxes}

    @classmethod
    def from_dict(cls, d: dict) -> SceneReport:
        return cls(checks=[Check(**{k: c[k] for k in Check.__dataclass_fields__ if k in c}) for c in d.get("checks", [])],
                   error=d.get("error"), boxes=d.get("boxes", {}))

    def text(self) -> str:
        """Plain lines for prompts ('measurements from the simulator')."""
        if self.error:
            return f"scene failed to build: {self.error}"
        lines = [f"[{'ok' if c.passed else 'FAIL'}] {c.name} {c.object}: {c.message}" for c in self.checks]
        return "\n".join(lines)


def _owners(built) -> list[str]:
    model = built.model
    owner = ["world"] * model.ngeom
    for g in built.robot.geom_ids:
        owner[int(g)] = "robot"
    for name, obj in built.objects.items():
        for g in obj.geom_ids:
            owner[int(g)] = name
    if built.table_geom_id is not None:
        for g in range(model.ngeom):
            if model.body(model.geom_bodyid[g]).name == "table":
                owner[g] = "table"
    owner[built.floor_geom_id] = "floor"
    return owner


def _contacts(model, data, owner: list[str]) -> dict[tuple[str, str], float]:
    """(owner a, owner b) sorted -> deepest penetration (m, positive) at the current state."""
    out: dict[tuple[str, str], float] = {}
    for i in range(data.ncon):
        c = data.contact[i]
        a, b = owner[c.geom1], owner[c.geom2]
        if a == b:
            continue
        key = tuple(sorted((a, b)))
        out[key] = max(out.get(key, -1.0), -float(c.dist))
    return out


def _interaction_point(built, data, name: str, box: np.ndarray) -> np.ndarray:
    """Handle of the first handled joint for articulated objects, else the AABB centre."""
    obj = built.objects[name]
    for j in obj.joints.values():
        if j.handle_body_id is not None:
            return data.xpos[j.handle_body_id].copy()
    return (box[:3] + box[3:]) / 2


def measure(built, data) -> dict[str, dict]:
    """Per-object measurements at the current state: box, centre, tilt, z axis."""
    out = {}
    for name, obj in built.objects.items():
        box = geo.geoms_aabb(built.model, data, geo.collision_geoms(built.model, obj.geom_ids))
        out[name] = {
            "box": box,
            "pos": data.xpos[obj.body_id].copy(),
            "tilt": geo.tilt_deg(data.xmat[obj.body_id]),
            "zaxis": geo.body_z_axis(data.xmat[obj.body_id]),
            "point": _interaction_point(built, data, name, box),
        }
    return out


def _support_height(cfg: SceneConfig, xy: np.ndarray, name: str, bottom: float, meas: dict) -> tuple[float, str]:
    """Highest surface under ``xy`` at or below ``bottom`` (+ tolerance): table, floor or another object."""
    t = cfg.table
    floor = t.floor_z if t.enabled else t.top_z
    best, what = floor, "floor"
    if t.enabled:
        cx, cy = t.center
        if abs(xy[0] - cx) <= t.size[0] / 2 and abs(xy[1] - cy) <= t.size[1] / 2:
            best, what = t.top_z, "table"
    for other, m in meas.items():
        if other == name:
            continue
        b = m["box"]
        if b[0] <= xy[0] <= b[3] and b[1] <= xy[1] <= b[4] and b[5] <= bottom + SUPPORT_GAP_M and b[5] > best:
            best, what = float(b[5]), other
    return best, what


def run_checks(
    cfg: SceneConfig,
    *,
    joint_requirements: dict[str, str] | None = None,
    settle: bool = True,
    built=None,
) -> SceneReport:
    """Build the scene, measure the initial state, optionally settle physics, and judge every object.

    ``joint_requirements``: articulated object name -> ``closed`` | ``open`` (the state the task needs).
    """
    from dexforge.assets.objects import OBJECTS
    from dexforge.errors import DexforgeError
    from dexforge.scene.builder import build_scene

    try:
        built = built or build_scene(cfg)
    except (DexforgeError, ValueError) as exc:
        return SceneReport(checks=[], error=str(exc))
    model = built.model
    data = built.make_data()
    owner = _owners(built)
    meas = measure(built, data)
    contacts = _contacts(model, data, owner)
    base = np.asarray(cfg.robot.base_pos, dtype=float)
    bq = np.asarray(cfg.robot.base_quat, dtype=float)
    palm = data.site_xpos[built.robot.palm_site_id].copy()
    req = dict(joint_requirements or {})
    checks: list[Check] = []

    for oc in cfg.objects:
        name = oc.name
        m = meas[name]
        box = m["box"]
        info = built.objects[name].info
        # scale range
        lo, hi = SCALE_RANGE
        checks.append(Check("scale_range", name, lo <= oc.scale <= hi, oc.scale, f"{lo}-{hi}",
                            f"scale {oc.scale:g}" + ("" if lo <= oc.scale <= hi else f" outside {lo}-{hi}")))
        # size against the real-world reference (semantic assets only)
        asset = OBJECTS.get(oc.asset)
        if info.kind not in ("primitive", "mesh"):
            ref = reference_size(oc.asset, asset.info.size)
            ext = tuple(s * oc.scale for s in asset.info.size)
            r = size_ratio(ext, ref)
            ok = SIZE_RATIO_RANGE[0] <= r <= SIZE_RATIO_RANGE[1]
            checks.append(Check("size", name, ok, r, f"{SIZE_RATIO_RANGE[0]}-{SIZE_RATIO_RANGE[1]} x reference",
                                f"largest extent {max(ext):.3f} m vs reference {max(ref):.3f} m (x{r:.2f})",
                                {"extent": max(ext), "reference": max(ref)}))
        # reach and position relative to the robot
        point = m["point"]
        dist = float(np.linalg.norm(point - base))
        checks.append(Check("reach", name, dist <= REACH_M, dist, f"<= {REACH_M} m from the robot base",
                            f"{dist:.3f} m from the robot base", {"point": point.tolist(), "base": base.tolist()}))
        centre = (box[:3] + box[3:]) / 2
        local = quat_rotate(quat_conj(bq), centre - base)
        checks.append(Check("in_front", name, bool(local[0] >= FRONT_MIN_M), float(local[0]),
                            f">= {FRONT_MIN_M} m in front of the base",
                            f"{local[0]:+.3f} m forward, {local[1]:+.3f} m left of the base",
                            {"local": local.tolist()}))
        # hidden behind a large object (segment palm -> object crosses the other's box)
        blockers = []
        for other, mo in meas.items():
            if other == name:
                continue
            ob = mo["box"]
            if max(ob[3:] - ob[:3]) < HIDING_EXTENT_M or geo.point_in_box(point, ob) or geo.point_in_box(palm, ob):
                continue
            if geo.segment_hits_box(palm, point, ob):
                blockers.append(other)
        checks.append(Check("hidden", name, not blockers, float(len(blockers)), "no large object in between",
                            "visible from the hand" if not blockers else f"hidden behind {', '.join(blockers)}",
                            {"blockers": blockers}))
        # interpenetration at the initial state
        pen = {(b if a == name else a): d for (a, b), d in contacts.items() if name in (a, b)}
        deep = {k: v for k, v in pen.items() if v > PENETRATION_TOL_M and k != "floor"}
        worst = max(deep.values()) if deep else max([0.0, *pen.values()])
        checks.append(Check("penetration", name, not deep, worst, f"<= {PENETRATION_TOL_M} m",
                            "no interpenetration" if not deep else
                            "penetrates " + ", ".join(f"{k} by {v:.3f} m" for k, v in deep.items()),
                            {"partners": {k: round(v, 5) for k, v in deep.items()}}))
        # support: resting on something, neither floating nor sunk
        bottom = float(box[2])
        support_z, support = _support_height(cfg, centre[:2], name, bottom, meas)
        gap = bottom - support_z
        touching = any(v > -0.005 for k, v in pen.items() if k not in ("robot",))
        ok = (touching and gap >= -PENETRATION_TOL_M) or abs(gap) <= SUPPORT_GAP_M
        if oc.fixed and not touching and abs(gap) <= SUPPORT_GAP_M:
            ok = True
        checks.append(Check("support", name, bool(ok), gap, f"|gap| <= {SUPPORT_GAP_M} m",
                            f"bottom {bottom:.3f} m, {support} at {support_z:.3f} m (gap {gap:+.3f} m)",
                            {"bottom": bottom, "support_z": support_z, "support": support}))
        # upright containers and bottles
        if info.upright:
            tilt = m["tilt"]
            checks.append(Check("upright", name, tilt <= UPRIGHT_TOL_DEG, tilt, f"<= {UPRIGHT_TOL_DEG} deg",
                                f"tilted {tilt:.1f} deg from upright", {"zaxis": m["zaxis"].tolist()}))
        # articulated joints in the state the task needs
        if name in req and info.joints:
            for jinfo in info.joints:
                bj = built.objects[name].joints[jinfo.name]
                q = float(data.qpos[bj.qpos_adr])
                span = max(abs(jinfo.range[1] - jinfo.range[0]), 1e-6)
                frac = abs(q - jinfo.closed) / span
                want = req[name]
                ok = frac <= JOINT_CLOSED_FRAC if want == "closed" else frac >= JOINT_OPEN_FRAC
                checks.append(Check("joint_state", name, ok, frac, f"{want} (open fraction "
                                    f"{'<= ' + str(JOINT_CLOSED_FRAC) if want == 'closed' else '>= ' + str(JOINT_OPEN_FRAC)})",
                                    f"joint {jinfo.name} at {q:.3f} ({frac:.0%} open); the task needs it {want}",
                                    {"joint": jinfo.name, "q": q, "want": want}))

    if settle:
        checks.extend(_settle_checks(built, data, meas, cfg))
    boxes = {n: [round(float(v), 5) for v in m["box"]] for n, m in meas.items()}
    return SceneReport(checks=checks, boxes=boxes)


def _settle_checks(built, data, meas0: dict, cfg: SceneConfig) -> list[Check]:
    """Simulate SETTLE_S seconds with the robot holding its pose; free objects must stay put."""
    model = built.model
    n = int(round(SETTLE_S / model.opt.timestep))
    data.ctrl[:] = built.init_ctrl
    try:
        for _ in range(n):
            mujoco.mj_step(model, data)
    except Exception as exc:  # pragma: no cover - mujoco raises on instabilities only in rare builds
        return [Check("stable", o, False, None, "", f"simulation failed: {exc}") for o in built.objects]
    if not np.all(np.isfinite(data.qpos)):
        return [Check("stable", o, False, None, "", "simulation diverged (NaN state)") for o in built.objects]
    meas1 = measure(built, data)
    out = []
    for name, obj in built.objects.items():
        if obj.free_qpos_adr is None:
            continue
        p0, p1 = meas0[name]["pos"], meas1[name]["pos"]
        d = p1 - p0
        drop = float(-d[2])
        slide = float(math.hypot(d[0], d[1]))
        ok = drop <= SETTLE_DROP_M and slide <= SETTLE_SLIDE_M and abs(d[2]) <= 0.05
        out.append(Check("stable", name, bool(ok), float(np.linalg.norm(d)),
                         f"drop <= {SETTLE_DROP_M} m, slide <= {SETTLE_SLIDE_M} m after {SETTLE_S} s",
                         f"moved {np.linalg.norm(d):.3f} m while settling (drop {drop:+.3f}, slide {slide:.3f})",
                         {"displacement": d.tolist(), "tilt_after": meas1[name]["tilt"]}))
    return out
