"""Offline reward / success / observation code assembled from the action modules.

Each action module renders plain Python source over the ``env`` API (:data:`dexforge.rewards.env_view.ENV_API`)
that goes through the same sandbox validation as model-written code. A stage's code defines helper functions
``terms_<i>(env, action) -> dict`` and ``success_<i>(env) -> (success, fail)``; the contract functions combine
them: one helper for a sub-stage, all of them for a whole-task stage (``no_subgoal`` mode: the reward sums
every sub-action's terms, success is the last one's). The shared pieces (the point the hand works on, the
destination, the prelude every helper starts with) are here, once.
"""

from __future__ import annotations

from dexforge.rewards.stage_info import StageFacts

CONTACT_N = 0.05
"""Contact force (N) above which a finger group counts as touching."""
DEFAULT_PUSH = (0.12, 0.0, 0.0)
"""World offset (m) of the goal of a move/push without a destination object: 12 cm forward of the start."""


def spec(facts: StageFacts):
    from dexforge.actions import get_action

    return get_action(facts.action)


def anchor_expr(f: StageFacts) -> str:
    """Expression for the point the hand works on: functional site, handle or object centre ([N, 3])."""
    o = repr(f.object)
    site = spec(f).anchor_site
    if site is not None:
        return f"env.site_pos({o}, {site!r})"
    if f.joint is not None:
        return f"env.handle_pos({o}, {f.joint!r})"
    zoff = 0.5 * f.object_size[2] if f.object_size else 0.03
    return f"(env.object_pos({o}) + torch.tensor([0.0, 0.0, {zoff:.4f}], dtype=torch.float64))"


def dest_expr(f: StageFacts, default_offset: tuple[float, float, float] = DEFAULT_PUSH) -> str:
    """Expression for the destination point [N, 3]: the destination object, else an offset from the start."""
    if f.dest is None:
        dx, dy, dz = default_offset
        return (f"(env.start_object_pos({f.object!r}) + "
                f"torch.tensor([{dx}, {dy}, {dz}], dtype=torch.float64))")
    return f"drawer_inside(env, {f.dest!r})"


SLIDE_MAX_M = 0.6
"""A destination whose first joint's range is at most this many units is taken as a drawer (a slide, in
metres; the library's hinges span 1.9-2.0 rad)."""
FRONT_BOARD_M = 0.015
"""Thickness (m) of a drawer's front board (its handle link sits on the board's outer face)."""
DRAWER_HELPER = f'''
def drawer_inside(env, name):
    # a drawer (slide joint): the middle of the part that is out of the chest, at the object's base height;
    # any other destination: its origin
    joints = env.joint_names(name)
    if len(joints) == 0:
        return env.object_pos(name)
    lim = env.joint_limits(name, joints[0])
    if float(lim[1] - lim[0]) > {SLIDE_MAX_M}:
        return env.object_pos(name)
    handle = env.handle_pos(name, joints[0])
    base = env.object_pos(name)
    u = handle[:, :2] - base[:, :2]
    u = u / torch.linalg.norm(u, dim=-1, keepdim=True).clamp(min=1e-6)
    out = (env.joint_qpos(name, joints[0]) - lim[0]).abs()
    back = {FRONT_BOARD_M} + 0.5 * (out - {FRONT_BOARD_M}).clamp(min=0.0)
    return torch.cat([handle[:, :2] - u * back[:, None], base[:, 2:3]], dim=-1)
'''
"""Helper every offline code file defines: the point a carried object goes to in/over a destination (the
open part of a drawer, whose origin is the chest's centre, 0.29 m from the middle of a drawer open 60 %)."""


def dest_top(f: StageFacts) -> float:
    """Height (m) of the destination's top above its origin (0 when unknown)."""
    return float(f.dest_size[2]) if f.dest_size else 0.0


def joint_progress(f: StageFacts) -> str:
    """Expression: the stage joint's fraction of its range ([N], unclamped)."""
    lo, hi = f.joint_range or (0.0, 1.0)
    return f"((env.joint_qpos({f.object!r}, {f.joint!r}) - {lo}) / {max(hi - lo, 1e-6)})"


def _prelude(f: StageFacts, with_action: bool = True) -> str:
    o = repr(f.object)
    out = (
        f"    p = {anchor_expr(f)}  # [N, 3]\n"
        f"    tips = torch.linalg.norm(env.fingertip_pos - p[:, None, :], dim=-1)  # [N, F]\n"
        f"    tip_d = tips.mean(-1)\n"
        f"    palm_d = torch.linalg.norm(env.palm_pos - p, dim=-1)\n"
        f"    cf = env.contact_forces({o})  # [N, 6]\n"
        f"    n_touch = (cf[:, :5] > {CONTACT_N}).double().sum(-1)\n"
    )
    if with_action:
        out += "    act = -(action.double() ** 2).mean(-1)\n"
    return out


def terms_fn(i: int, f: StageFacts) -> tuple[str, dict[str, float]]:
    """Source of ``terms_<i>`` and its term weights."""
    sp = spec(f)
    return f"def terms_{i}(env, action):\n" + _prelude(f) + sp.terms_source(f), sp.weights(f)


def success_fn(i: int, f: StageFacts) -> str:
    bad = "    bad = ~torch.isfinite(env.palm_pos).all(-1) | (env.penetration() > 0.05)\n"
    return (f"def success_{i}(env):\n" + _prelude(f, with_action=False) + bad + spec(f).success_source(f)
            + "    return ok & ~bad, bad\n")


def obs_fn(i: int, f: StageFacts) -> str:
    sp = spec(f)
    lines = (
        f"def obs_{i}(env):\n"
        f"    p = {anchor_expr(f)}\n"
        "    n = p.shape[0]\n"
        "    out = {'palm_to_obj': p - env.palm_pos,\n"
        "           'tips_to_obj': (env.fingertip_pos - p[:, None, :]).reshape(n, -1),\n"
        f"           'touch': (env.contact_forces({f.object!r})[:, :5] > {CONTACT_N}).double()}}\n"
    )
    if f.joint is not None:
        lines += f"    out['joint_progress'] = {joint_progress(f)}[:, None]\n"
    if sp.obs_goal:
        off = getattr(sp, "default_offset", DEFAULT_PUSH)
        lines += f"    out['obj_to_goal'] = {dest_expr(f, off)} - env.object_pos({f.object!r})\n"
    if sp.obs_rise:
        lines += (f"    out['rise'] = (env.object_pos({f.object!r})[:, 2] - "
                  f"env.start_object_pos({f.object!r})[:, 2])[:, None]\n")
    lines += sp.obs_source(f)
    lines += "    if env.has_target:\n        out['palm_to_target'] = env.target_pos - env.palm_pos\n"
    return lines + "    return out\n"


def _parts(facts: StageFacts) -> list[StageFacts]:
    if facts.actions:
        return [StageFacts(**{k: v for k, v in a.items() if k != "actions"}) for a in facts.actions]
    return [facts]


HEADER = "import math\n\nimport torch\n\n" + DRAWER_HELPER + "\n\n"


def render_reward(facts: StageFacts) -> str:
    """``compute_dense_reward`` source (with its ``WEIGHTS``) for a stage or a whole task."""
    parts = _parts(facts)
    helpers, weights, calls = [], {}, []
    for i, f in enumerate(parts):
        src, w = terms_fn(i, f)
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
    return HEADER + success_fn(i, parts[i]) + "\n\n" + main


def render_obs(facts: StageFacts) -> str:
    """``obs_extra`` source: features of every object the stage (or task) touches."""
    parts = _parts(facts)
    body = "def obs_extra(env):\n    feats = {}\n"
    seen = set()
    for i, f in enumerate(parts):
        key = (f.object, f.joint, f.dest, spec(f).obs_goal)
        if key in seen:
            continue
        seen.add(key)
        body += f"    for k, v in obs_{i}(env).items():\n        feats['s{i}_' + k] = v\n"
    helpers = [obs_fn(i, f) for i, f in enumerate(parts)]
    return HEADER + "\n\n".join(helpers) + "\n\n" + body + "    return feats\n"
