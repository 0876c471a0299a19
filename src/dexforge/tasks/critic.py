"""The offline critic: turns failed geometric checks into directives (scale / move / rotate / open / close).

It works in three passes, re-measuring the scene in between so that later fixes see earlier ones:

A. shape and state: rescale (toward the real-world reference, into 0.3-2.0), rotate upright, set joints;
B. horizontal placement: objects out of reach, behind the robot, hidden, interpenetrating another object
   or the robot, or off the table go to the nearest free admissible spot (placement rules);
C. vertical placement: sunk or floating objects move onto the highest surface under them; objects that
   slid or rolled while settling move to where they came to rest.

The numbers come from the simulator; the directives are applied by :func:`apply_directives`.
"""

from __future__ import annotations

import math

import numpy as np

from dexforge.scene.config import SceneConfig
from dexforge.tasks import placement as pl
from dexforge.tasks.checks import SceneReport, run_checks
from dexforge.tasks.directives import Directive, apply_directives
from dexforge.tasks.references import SCALE_RANGE, reference_size


def _round(v: float, nd: int = 3) -> float:
    r = round(float(v), nd)
    return 0.0 if r == 0 else r


def _upright_rotation(zaxis) -> list[tuple[str, float]]:
    """World rotate_x then rotate_y (degrees) that bring the body z axis to world +z."""
    zx, zy, zz = (float(c) for c in zaxis)
    out = []
    theta = math.degrees(math.atan2(zy, zz))
    if abs(theta) > 0.5:
        out.append(("rotate_x", _round(theta, 2)))
    zz2 = math.hypot(zy, zz)
    phi = math.degrees(math.atan2(-zx, zz2))
    if abs(phi) > 0.5:
        out.append(("rotate_y", _round(phi, 2)))
    return out


def _scale_factor(cfg_obj, ratio: float | None) -> float | None:
    lo, hi = SCALE_RANGE
    target = cfg_obj.scale / ratio if ratio else cfg_obj.scale
    target = min(max(target, lo), hi)
    f = target / cfg_obj.scale
    return None if abs(f - 1) < 1e-3 else _round(f, 4)


def _pass_a(cfg: SceneConfig, report: SceneReport) -> list[Directive]:
    out: list[Directive] = []
    by_obj: dict[str, dict[str, object]] = {}
    for c in report.failures:
        by_obj.setdefault(c.object, {})[c.name] = c
    for o in cfg.objects:
        fails = by_obj.get(o.name, {})
        if "size" in fails or "scale_range" in fails:
            ratio = fails["size"].value if "size" in fails else None
            f = _scale_factor(o, ratio)
            if f is not None:
                out.append(Directive(o.name, "scale", f))
        if "upright" in fails:
            for op, deg in _upright_rotation(fails["upright"].data["zaxis"]):
                out.append(Directive(o.name, op, deg))
        if "joint_state" in fails:
            c = fails["joint_state"]
            out.append(Directive(o.name, "close" if c.data["want"] == "closed" else "open", None, c.data["joint"]))
    return out


def _workspace(cfg: SceneConfig, keepout) -> pl.Workspace:
    robot = {"base_pos": list(cfg.robot.base_pos), "base_quat": list(cfg.robot.base_quat), "keepout": keepout}
    table = {"center": list(cfg.table.center), "size": list(cfg.table.size), "top_z": cfg.table.top_z}
    return pl.Workspace.from_context(robot, table)


def _footprint(name: str, box, fixed: bool = False) -> pl.Footprint:
    b = np.asarray(box, dtype=float)
    ext = b[3:] - b[:3]
    return pl.Footprint(name, (b[:2] + b[3:5]) / 2, 0.5 * math.hypot(ext[0], ext[1]), max(ext) > pl.LARGE_EXTENT_M,
                        float(ext[2]), half=ext[:2] / 2, fixed=fixed)


def _is_fixed(o) -> bool:
    from dexforge.assets.objects import OBJECTS

    return bool(o.fixed or (o.asset in OBJECTS and OBJECTS.get(o.asset).info.fixed_base))


_RELOCATE = ("reach", "in_front", "hidden")


def _needs_relocation(report: SceneReport, name: str) -> bool:
    for c in report.failures:
        if c.object != name:
            continue
        if c.name in _RELOCATE:
            return True
        if c.name == "penetration" and any(p not in ("table", "floor") for p in c.data.get("partners", {})):
            return True
        if c.name == "support" and c.data.get("support") == "floor" and c.data.get("gap", 0) > 0.05:
            return True  # off the table edge: bring it back rather than dropping it to the floor
    for c in report.checks:
        if c.object == name and c.name == "support" and c.data.get("support") == "floor" and c.data["gap"] > 0.05:
            return True
    return False


def _keepout(cfg: SceneConfig) -> list:
    from dexforge.scene.builder import build_scene
    from dexforge.tasks.geometry import robot_keepout

    bare = cfg.model_copy(update={"objects": []}, deep=True)
    built = build_scene(bare)
    return robot_keepout(built, built.make_data(), cfg.table.top_z + 1.0)


def _pass_b(cfg: SceneConfig, report: SceneReport, keepout) -> list[Directive]:
    ws = _workspace(cfg, keepout)
    movers = [o for o in cfg.objects if _needs_relocation(report, o.name) and o.name in report.boxes]
    if not movers:
        return []
    # large objects first: they constrain the rest
    movers.sort(key=lambda o: -_footprint(o.name, report.boxes[o.name]).radius)
    mover_names = {o.name for o in movers}
    placed = [_footprint(n, b) for n, b in report.boxes.items() if n not in mover_names]
    for o in cfg.objects:  # keep the swing zone in front of articulated parts free
        if o.name in report.boxes and o.name not in mover_names and _is_fixed(o):
            fp = _footprint(o.name, report.boxes[o.name])
            front = ws.base[:2] - fp.xy
            front /= max(np.linalg.norm(front), 1e-9)
            placed.append(pl.Footprint(o.name + "__swing", fp.xy + front * (fp.half.min() + 0.15), 0.2, False))
    out = []
    for o in movers:
        fp = _footprint(o.name, report.boxes[o.name], _is_fixed(o))
        on_table = not (fp.fixed and fp.height > pl.FLOOR_HEIGHT_M)
        xy = pl.nearest_free_spot(fp, ws, placed, on_table=on_table)
        if xy is None:
            # no admissible spot: at least back away from what it penetrates (the robot: away from the base)
            pen = next((c for c in report.failures if c.object == o.name and c.name == "penetration"), None)
            if pen is None:
                continue
            away = fp.xy - ws.base[:2]
            away /= max(np.linalg.norm(away), 1e-9)
            xy = fp.xy + away * (max(pen.data.get("partners", {}).values(), default=0.0) + 0.03)
        d = xy - fp.xy
        if abs(d[0]) > 1e-3:
            out.append(Directive(o.name, "move_x", _round(d[0])))
        if abs(d[1]) > 1e-3:
            out.append(Directive(o.name, "move_y", _round(d[1])))
        placed.append(fp.moved(xy))
    return out


def _pass_c(cfg: SceneConfig, report: SceneReport, settled: SceneReport | None) -> list[Directive]:
    out = []
    for c in report.failures:
        if c.name == "support":
            dz = -float(c.value)
            if abs(dz) > 1e-3:
                out.append(Directive(c.object, "move_z", _round(dz + (0.001 if dz > 0 else 0.0), 4)))
    if settled is not None:
        others = {c.object for c in settled.failures if c.name != "stable"}
        for c in settled.failures:
            if c.name == "stable" and c.object not in others:
                dx, dy, dz = c.data["displacement"]
                for op, v in (("move_x", dx), ("move_y", dy), ("move_z", dz)):
                    if abs(v) > 2e-3:
                        out.append(Directive(c.object, op, _round(v, 4)))
    return out


def _merge(directives: list[Directive]) -> list[Directive]:
    """Combine consecutive moves/scales of the same object and axis (sums / products)."""
    out: list[Directive] = []
    for d in directives:
        prev = out[-1] if out else None
        if prev and prev.object == d.object and prev.op == d.op and d.op.startswith("move_"):
            out[-1] = Directive(d.object, d.op, _round(prev.value + d.value, 4))
        elif prev and prev.object == d.object and prev.op == d.op == "scale":
            out[-1] = Directive(d.object, "scale", _round(prev.value * d.value, 4))
        else:
            out.append(d)
    return [d for d in out if d.value is None or d.op == "scale" or abs(d.value) > 1e-4]


def critique(cfg: SceneConfig, report: SceneReport, joint_requirements: dict[str, str] | None = None, *,
             stage_targets: list[dict] | None = None) -> list[Directive]:
    """Directives that repair every failed check of ``report`` (empty when the scene passes).

    Failed ``feasible`` checks (no IK or plan to a stage target, :mod:`dexforge.tasks.feasibility`) are
    repaired by relocating the object to the nearest spot that passes every check, when ``stage_targets``
    is given."""
    if report.error or report.passed:
        return []
    req = joint_requirements or {}
    if all(c.name == "feasible" for c in report.failures):
        if not stage_targets:
            return []
        from dexforge.tasks.feasibility import feasibility_directives

        return feasibility_directives(cfg, report, stage_targets, req)[0]
    out = _pass_a(cfg, report)
    cur = apply_directives(cfg, out) if out else cfg
    rep = run_checks(cur, joint_requirements=req, settle=False) if out else report
    keepout = _keepout(cfg)
    b = _pass_b(cur, rep, keepout)
    if b:
        out += b
        cur = apply_directives(cur, b)
        rep = run_checks(cur, joint_requirements=req, settle=False)
    for step in (0.05, 0.1, 0.15):  # still touching the robot: back away from the base in growing steps
        stuck = [c.object for c in rep.failures if c.name == "penetration" and "robot" in c.data.get("partners", {})]
        if not stuck:
            break
        extra = []
        for name in stuck:
            box = np.asarray(rep.boxes[name])
            away = (box[:2] + box[3:5]) / 2 - np.asarray(cfg.robot.base_pos[:2])
            away /= max(np.linalg.norm(away), 1e-9)
            extra += [Directive(name, "move_x", _round(away[0] * step)), Directive(name, "move_y", _round(away[1] * step))]
        out += extra
        cur = apply_directives(cur, extra)
        rep = run_checks(cur, joint_requirements=req, settle=False)
    stable_only = any(c.name == "stable" for c in report.failures)
    settled = run_checks(cur, joint_requirements=req, settle=True) if stable_only and not rep.failures else None
    out += _pass_c(cur, rep, settled)
    return _merge(out)


def describe_issues(report: SceneReport) -> list[str]:
    return [f"{c.object}: {c.name}: {c.message}" for c in report.failures]


def reference_note(asset: str, size) -> str:
    ref = reference_size(asset, size)
    return "x".join(f"{s:g}" for s in ref)
