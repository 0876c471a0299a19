"""Offline reward / success / observation code, one template per atomic action.

Each template renders plain Python source over the ``env`` API (:data:`dexforge.rewards.env_view.ENV_API`)
that goes through the same sandbox validation as model-written code. A stage's code defines helper
functions ``terms_<i>(env, action) -> dict`` and ``success_<i>(env) -> (success, fail)``; the contract
functions combine them: one helper for a sub-stage, all of them for a whole-task stage (``no_subgoal``
mode: the reward sums every sub-action's terms, success is the last one's).
"""

from __future__ import annotations

from dexforge.rewards.stage_info import StageFacts

CONTACT_N = 0.05
"""Contact force (N) above which a finger group counts as touching."""
SLIP_SPEED = 0.03
"""Object speed (m/s) under which a gripped object counts as not slipping (grasp success)."""
REST_SPEED = 0.05
"""Object speed (m/s) under which a released object counts as resting (release success)."""
REST_STEPS = 3
"""Consecutive control steps a released object must rest (not the top of a bounce)."""
RIM_CLEARANCE = 0.02
"""Metres a carried object's origin (its bottom) must be above the destination's top to be "above" it; a
released object resting in/on the destination is below that top + this clearance."""
CARRY_HEIGHT_TOL = 0.05
"""Metres a carried object may be off the stage target's height (move success, when the target is known)."""


def _anchor(f: StageFacts) -> str:
    """Expression for the point the hand works on: handle, activation site or object centre."""
    o = repr(f.object)
    if f.action == "press":
        return f"env.site_pos({o}, 'activation')"
    if f.joint is not None:
        return f"env.handle_pos({o}, {f.joint!r})" if f.action in ("open", "close", "grasp", "approach") else (
            f"env.handle_pos({o}, {f.joint!r})")
    zoff = 0.5 * f.object_size[2] if f.object_size else 0.03
    return f"(env.object_pos({o}) + torch.tensor([0.0, 0.0, {zoff:.4f}], dtype=torch.float64))"


def _dest(f: StageFacts) -> str:
    if f.dest is None:
        return f"(env.start_object_pos({f.object!r}) + torch.tensor([0.12, 0.0, 0.0], dtype=torch.float64))"
    return f"env.object_pos({f.dest!r})"


def _common(i: int, f: StageFacts) -> str:
    o = repr(f.object)
    return (
        f"    p = {_anchor(f)}  # [N, 3]\n"
        f"    tips = torch.linalg.norm(env.fingertip_pos - p[:, None, :], dim=-1)  # [N, F]\n"
        f"    tip_d = tips.mean(-1)\n"
        f"    palm_d = torch.linalg.norm(env.palm_pos - p, dim=-1)\n"
        f"    cf = env.contact_forces({o})  # [N, 6]\n"
        f"    n_touch = (cf[:, :5] > {CONTACT_N}).double().sum(-1)\n"
        f"    act = -(action.double() ** 2).mean(-1)\n"
    )


def _terms(i: int, f: StageFacts) -> tuple[str, dict[str, float]]:
    """Source of ``terms_<i>`` and its term weights."""
    a, o = f.action, repr(f.object)
    head = f"def terms_{i}(env, action):\n" + _common(i, f)
    w: dict[str, float] = {}
    if a == "approach":
        body = (
            "    if env.has_target:\n"
            "        d = torch.linalg.norm(env.palm_pos - env.target_pos, dim=-1)\n"
            "        dq = (env.palm_quat * env.target_quat).sum(-1).abs().clamp(1e-8, 1 - 1e-8)\n"
            "        ang = 2 * torch.arccos(dq)\n"
            "    else:\n"
            "        d = palm_d\n"
            "        ang = torch.zeros_like(d)\n"
            "    return {'reach': 1 - torch.tanh(5 * d), 'reach_fine': 1 - torch.tanh(30 * d),\n"
            "            'orient': 1 - ang / math.pi, 'action': act}\n"
        )
        w = {"reach": 1.0, "reach_fine": 0.5, "orient": 0.3, "action": 0.01}
    elif a == "grasp":
        body = (
            "    moved = torch.linalg.norm(env.object_pos(" + o + ") - env.start_object_pos(" + o + "), dim=-1)\n"
            "    return {'tips': 1 - torch.tanh(10 * tip_d), 'palm': 1 - torch.tanh(10 * palm_d),\n"
            "            'touch': n_touch / 5.0, 'moved': -moved, 'action': act}\n"
        )
        w = {"tips": 1.0, "palm": 0.3, "touch": 1.0, "moved": 1.0 if f.joint is None else 0.0, "action": 0.01}
    elif a == "lift":
        h = f.lift_height
        body = (
            f"    h = env.object_pos({o})[:, 2] - env.start_object_pos({o})[:, 2]\n"
            f"    return {{'tips': 1 - torch.tanh(10 * tip_d), 'touch': n_touch / 5.0,\n"
            f"            'lift': h.clamp(-0.1, {h}) / {h}, 'action': act}}\n"
        )
        w = {"tips": 0.5, "touch": 0.5, "lift": 2.0, "action": 0.01}
    elif a in ("move", "place", "push"):
        body = (
            f"    goal = {_dest(f)}\n"
            f"    obj = env.object_pos({o})\n"
            "    dxy = torch.linalg.norm(obj[:, :2] - goal[:, :2], dim=-1)\n"
            f"    h = obj[:, 2] - env.start_object_pos({o})[:, 2]\n"
            "    return {'tips': 1 - torch.tanh(10 * tip_d), 'touch': n_touch / 5.0,\n"
            "            'to_goal': 1 - torch.tanh(5 * dxy), 'to_goal_fine': 1 - torch.tanh(25 * dxy),\n"
            "            'height': -torch.abs(h).clamp(max=0.3) if " + str(a == "push") + " else h.clamp(-0.1, 0.1),\n"
            "            'action': act}\n"
        )
        w = {"tips": 0.3, "touch": 0.3, "to_goal": 1.5, "to_goal_fine": 0.5, "height": 0.5, "action": 0.01}
    elif a == "release":
        body = (
            f"    obj = env.object_pos({o})\n"
            "    v = torch.linalg.norm(env.object_linvel(" + o + "), dim=-1)\n"
            "    return {'open_hand': torch.tanh(10 * tip_d), 'no_touch': 1 - n_touch / 5.0,\n"
            "            'still': 1 - torch.tanh(5 * v), 'action': act}\n"
        )
        w = {"open_hand": 1.0, "no_touch": 1.0, "still": 0.5, "action": 0.01}
    elif a in ("open", "close"):
        lo, hi = f.joint_range or (0.0, 1.0)
        body = (
            f"    q = env.joint_qpos({o}, {f.joint!r})\n"
            f"    prog = ((q - {lo}) / {max(hi - lo, 1e-6)}).clamp(0, 1)\n"
            + ("    prog = 1 - prog\n" if a == "close" else "")
            + "    return {'tips': 1 - torch.tanh(10 * tip_d), 'palm': 1 - torch.tanh(10 * palm_d),\n"
            "            'touch': n_touch / 5.0, 'progress': prog, 'action': act}\n"
        )
        w = {"tips": 0.5, "palm": 0.5, "touch": 0.5, "progress": 5.0, "action": 0.01}
    elif a == "rotate":
        body = (
            f"    dq = (env.object_quat({o}) * env.start_object_quat({o})).sum(-1).abs().clamp(1e-8, 1 - 1e-8)\n"
            "    ang = 2 * torch.arccos(dq)\n"
            f"    return {{'tips': 1 - torch.tanh(10 * tip_d), 'touch': n_touch / 5.0,\n"
            f"            'turn': ang.clamp(max={f.angle}) / {f.angle}, 'action': act}}\n"
        )
        w = {"tips": 0.5, "touch": 0.5, "turn": 2.0, "action": 0.01}
    elif a == "press":
        body = (
            "    near = tips.min(-1).values\n"
            f"    pressed = env.activated({o}).double()\n"
            "    return {'reach': 1 - torch.tanh(10 * near), 'reach_fine': 1 - torch.tanh(50 * near),\n"
            "            'pressed': pressed, 'action': act}\n"
        )
        w = {"reach": 1.0, "reach_fine": 0.5, "pressed": 3.0, "action": 0.01}
    else:  # pragma: no cover - classify_action only returns ACTIONS
        raise ValueError(f"no template for action '{a}'")
    return head + body, w


def _success(i: int, f: StageFacts) -> str:
    a, o = f.action, repr(f.object)
    head = f"def success_{i}(env):\n" + _common(i, f).replace("    act = -(action.double() ** 2).mean(-1)\n", "")
    bad = "    bad = ~torch.isfinite(env.palm_pos).all(-1) | (env.penetration() > 0.05)\n"
    if a == "approach":
        tol_ang = min(f.angle, 0.5236) if f.angle < 1.5 else 0.2618
        body = (
            "    if env.has_target:\n"
            "        d = torch.linalg.norm(env.palm_pos - env.target_pos, dim=-1)\n"
            "        dq = (env.palm_quat * env.target_quat).sum(-1).abs().clamp(1e-8, 1 - 1e-8)\n"
            f"        ok = (d < {f.distance}) & (2 * torch.arccos(dq) < {tol_ang:.4f})\n"
            "    else:\n"
            f"        ok = palm_d < {max(f.distance, 0.08)}\n"
        )
    elif a == "grasp":
        # contact by the thumb and >= 2 fingers (or the parsed count), held without slipping for `hold_s`
        fingers = max(min(f.min_contacts, 5) - 1, 2)
        body = (
            f"    touch = cf[:, :5] > {CONTACT_N}\n"
            f"    grip = touch[:, 0] & (touch[:, 1:5].double().sum(-1) >= {fingers}) & (tip_d < 0.1)\n"
            f"    still = torch.linalg.norm(env.object_linvel({o}), dim=-1) < {SLIP_SPEED}\n"
            f"    ok = env.streak('grasp_hold', grip & still) >= max(1, round({max(f.hold_s, 0.0)} / env.dt))\n"
            + (f"    bad = bad | (torch.linalg.norm(env.object_pos({o}) - env.start_object_pos({o}), dim=-1) > 0.15)\n"
               if f.joint is None else "")
        )
    elif a == "lift":
        body = (
            f"    h = env.object_pos({o})[:, 2] - env.start_object_pos({o})[:, 2]\n"
            f"    ok = (h >= {f.lift_height}) & (n_touch >= 2)\n"
            "    bad = bad | (h < -0.05) | (palm_d > 0.3)\n"
        )
    elif a in ("move", "place", "push"):
        tol = max(f.distance, 0.04)
        body = (
            f"    goal = {_dest(f)}\n"
            f"    obj = env.object_pos({o})\n"
            "    dxy = torch.linalg.norm(obj[:, :2] - goal[:, :2], dim=-1)\n"
            f"    ok = dxy < {tol}\n"
            + (f"    ok = ok & (torch.linalg.norm(env.object_linvel({o}), dim=-1) < 0.2)\n" if a == "place" else "")
            + (_held_above(f) if a == "move" else "")
            + (f"    bad = bad | (obj[:, 2] < env.start_object_pos({o})[:, 2] - 0.1)\n")
        )
    elif a == "release":
        # no hand contact at all (palm included), fingers away, and the object resting (for REST_STEPS) in/on
        # the destination: an object flung past it, or still falling, is not released into it
        body = (
            "    free = (cf <= " + str(CONTACT_N) + ").all(-1) & (tip_d > 0.05)\n"
            f"    rest = torch.linalg.norm(env.object_linvel({o}), dim=-1) < {REST_SPEED}\n"
            + (f"    dest = env.object_pos({f.dest!r})\n"
               f"    dxy = torch.linalg.norm(env.object_pos({o})[:, :2] - dest[:, :2], dim=-1)\n"
               f"    rest = rest & (dxy < {max(f.distance, 0.06)})"
               f" & (env.object_pos({o})[:, 2] - dest[:, 2] < {_dest_top(f) + RIM_CLEARANCE:.4f})\n"
               if f.dest is not None else "")
            + f"    ok = env.streak('released', free & rest) >= {REST_STEPS}\n"
            # fell below the destination's base / off the table (it drops from where the hand held it)
            + (f"    bad = bad | (env.object_pos({o})[:, 2] < env.object_pos({f.dest!r})[:, 2] - 0.05)\n"
               if f.dest is not None else
               f"    bad = bad | (env.object_pos({o})[:, 2] < env.start_object_pos({o})[:, 2] - 0.3)\n")
        )
    elif a in ("open", "close"):
        lo, hi = f.joint_range or (0.0, 1.0)
        body = (
            f"    prog = (env.joint_qpos({o}, {f.joint!r}) - {lo}) / {max(hi - lo, 1e-6)}\n"
            + (f"    ok = prog >= {f.open_fraction}\n" if a == "open" else f"    ok = prog <= {f.open_fraction}\n")
        )
    elif a == "rotate":
        body = (
            f"    dq = (env.object_quat({o}) * env.start_object_quat({o})).sum(-1).abs().clamp(1e-8, 1 - 1e-8)\n"
            f"    ok = (2 * torch.arccos(dq) >= {f.angle}) & (n_touch >= 2)\n"
        )
    else:  # press
        body = f"    ok = env.activated({o})\n"
    return head + bad + body + "    return ok & ~bad, bad\n"


def _dest_top(f: StageFacts) -> float:
    """Height (m) of the destination's top above its origin (0 when unknown)."""
    return float(f.dest_size[2]) if f.dest_size else 0.0


def _held_above(f: StageFacts) -> str:
    """Success lines of ``move``: the object is held (thumb or >= 2 finger groups touching, fingertips near)
    and above the destination (its origin over the destination's top + RIM_CLEARANCE, or over its own start
    height without a destination), at the stage target's height when that is known: "held above the bowl"."""
    o = repr(f.object)
    base = f"env.object_pos({f.dest!r})[:, 2]" if f.dest is not None else f"env.start_object_pos({o})[:, 2]"
    top = _dest_top(f) if f.dest is not None else 0.0
    out = (f"    rise = obj[:, 2] - {base}\n"
           f"    ok = ok & (rise > {top + RIM_CLEARANCE:.4f}) & (n_touch >= 2) & (tip_d < 0.1)\n")
    if f.dest is not None and f.target_height is not None:
        out += f"    ok = ok & (torch.abs(rise - {f.target_height:.4f}) < {max(CARRY_HEIGHT_TOL, f.distance):.4f})\n"
    return out


def _obs_lines(f: StageFacts) -> str:
    lines = (
        f"    p = {_anchor(f)}\n"
        "    n = p.shape[0]\n"
        "    out = {'palm_to_obj': p - env.palm_pos,\n"
        "           'tips_to_obj': (env.fingertip_pos - p[:, None, :]).reshape(n, -1),\n"
        f"           'touch': (env.contact_forces({f.object!r})[:, :5] > {CONTACT_N}).double()}}\n"
    )
    if f.joint is not None:
        lo, hi = f.joint_range or (0.0, 1.0)
        lines += f"    out['joint_progress'] = ((env.joint_qpos({f.object!r}, {f.joint!r}) - {lo}) / {max(hi - lo, 1e-6)})[:, None]\n"
    if f.action in ("move", "place", "push", "release"):
        lines += f"    out['obj_to_goal'] = {_dest(f)} - env.object_pos({f.object!r})\n"
    if f.action in ("lift", "rotate"):
        lines += f"    out['rise'] = (env.object_pos({f.object!r})[:, 2] - env.start_object_pos({f.object!r})[:, 2])[:, None]\n"
    lines += "    if env.has_target:\n        out['palm_to_target'] = env.target_pos - env.palm_pos\n"
    return lines


def _parts(facts: StageFacts) -> list[StageFacts]:
    if facts.actions:
        return [StageFacts(**{k: v for k, v in a.items() if k != "actions"}) for a in facts.actions]
    return [facts]


HEADER = "import math\n\nimport torch\n\n"


def render_reward(facts: StageFacts) -> str:
    """``compute_dense_reward`` source (with its ``WEIGHTS``) for a stage or a whole task."""
    parts = _parts(facts)
    helpers, weights, calls = [], {}, []
    for i, f in enumerate(parts):
        src, w = _terms(i, f)
        helpers.append(src)
        prefix = "" if len(parts) == 1 else f"s{i}_{f.action}_"
        calls.append((i, prefix))
        weights.update({prefix + k: v for k, v in w.items()})
    wl = "WEIGHTS = {\n" + "".join(f"    {k!r}: {v},\n" for k, v in weights.items()) + "}\n"
    main = "def compute_dense_reward(env, action):\n    terms = {}\n"
    for i, prefix in calls:
        main += f"    for k, v in terms_{i}(env, action).items():\n        terms[{prefix!r} + k] = v\n"
    main += ("    total = sum(WEIGHTS.get(k, 0.0) * v for k, v in terms.items())\n"
             "    return total, terms\n")
    return HEADER + wl + "\n\n" + "\n\n".join(helpers) + "\n\n" + main


def render_success(facts: StageFacts) -> str:
    """``evaluate`` source: a whole-task stage succeeds when its last sub-action does."""
    parts = _parts(facts)
    i = len(parts) - 1
    main = (f"def evaluate(env):\n    success, fail = success_{i}(env)\n"
            "    return {'success': success & ~fail, 'fail': fail}\n")
    return HEADER + _success(i, parts[i]) + "\n\n" + main


def render_obs(facts: StageFacts) -> str:
    """``obs_extra`` source: features of every object the stage (or task) touches."""
    parts = _parts(facts)
    body = "def obs_extra(env):\n    feats = {}\n"
    seen = set()
    for i, f in enumerate(parts):
        key = (f.object, f.joint, f.dest, f.action in ("move", "place", "push", "release"))
        if key in seen:
            continue
        seen.add(key)
        body += f"    for k, v in obs_{i}(env).items():\n        feats['s{i}_' + k] = v\n"
    helpers = [f"def obs_{i}(env):\n" + _obs_lines(f) + "    return out\n" for i, f in enumerate(parts)]
    return HEADER + "\n\n".join(helpers) + "\n\n" + body + "    return feats\n"
