"""The offline generator behind the heuristic responders: proposals, instruction expansion, placement.

Everything here reads plain dicts (the structured ``context`` a request carries) and returns plain dicts
the responders serialise; nothing is canned: proposals come from affordance families over the library
passed in, placements from the solver in :mod:`dexforge.tasks.placement`.
"""

from __future__ import annotations

import math
import re

import numpy as np

from dexforge.tasks import placement as pl
from dexforge.tasks.families import (
    FAMILIES,
    Family,
    enumerate_candidates,
    environment_for,
    part_word,
    small_graspable,
    words,
)

# ----------------------------------------------------------------------------------------------- steps


def _step(action: str, obj: str, mode: str, text: str, reason: str, target: str | None = None) -> dict:
    return {"action": action, "object": obj, "target": target, "control_mode": mode, "text": text, "reason": reason}


def family_steps(fam: Family, names: list[str], objs: tuple[dict, ...]) -> list[dict]:
    a = names[0]
    wa = words(objs[0])
    wb = words(objs[1]) if len(objs) > 1 else ""
    part = part_word(objs[-1]) if fam.id in ("open", "close", "store_in", "press") else ""
    slide = any(j["type"] == "slide" for j in objs[-1].get("articulated_joints") or [])
    reach = "gross arm motion brings the palm next to the object"
    fingers = "finger-level contact control"
    if fam.id == "lift":
        return [_step("approach", a, "arm", f"approach the {wa}", reach),
                _step("grasp", a, "hand", f"grasp the {wa}", fingers),
                _step("lift", a, "both", f"lift the {wa}", "the arm raises while the fingers keep the grip")]
    if fam.id in ("place_in", "stack", "place_on"):
        b = names[1]
        prep = "into" if fam.id == "place_in" else "onto"
        return [_step("approach", a, "arm", f"approach the {wa}", reach),
                _step("grasp", a, "hand", f"grasp the {wa}", fingers),
                _step("move", a, "arm", f"move the {wa} above the {wb}", "transport through free space", target=b),
                _step("release", a, "hand", f"release the {wa} {prep} the {wb}", "open the fingers", target=b)]
    if fam.id == "open":
        verb = "pull" if slide else "open"
        return [_step("approach", a, "arm", f"approach the {wa} {part} handle", reach),
                _step("grasp", a, "hand", f"grasp the {part} handle", fingers),
                _step(verb, a, "both", f"{verb} the {wa} {part}", "the arm moves the handle along its arc while the hand holds it")]
    if fam.id == "close":
        verb = "push" if slide else "close"
        return [_step("approach", a, "arm", f"approach the open {part} of the {wa}", reach),
                _step(verb, a, "both", f"{verb} the {wa} {part} shut", "the palm pushes the part back along its motion")]
    if fam.id == "store_in":
        b = names[1]
        verb = "pull" if slide else "open"
        # the part is opened as the open family does it (approach and grasp its handle first: pulling with
        # no hand at the handle opened nothing, 0/64 worlds), then the object is carried in
        return [_step("approach", b, "arm", f"approach the {wb} {part} handle", reach),
                _step("grasp", b, "hand", f"grasp the {part} handle", fingers),
                _step(verb, b, "both", f"{verb} the {wb} {part}", "reach the handle and move it open"),
                _step("release", b, "hand", f"let go of the {part} handle", "open the fingers before moving on"),
                _step("approach", a, "arm", f"approach the {wa}", reach),
                _step("grasp", a, "hand", f"grasp the {wa}", fingers),
                _step("move", a, "arm", f"move the {wa} into the {wb}", "transport into the opening", target=b),
                _step("release", a, "hand", f"release the {wa} inside the {wb}", "open the fingers", target=b)]
    if fam.id == "press":
        act = "press" if "press" in objs[0].get("affordances", ()) else "rotate"
        if act == "press" and objs[0].get("activation_joint") == "button":
            # a button is pressed from above by the index finger, not grasped first (grasping the flashlight
            # and then moving the palm to press rolled it out of the hand, 0/8 worlds)
            return [_step("approach", a, "arm", f"approach the {wa} {part} from above", reach),
                    _step(act, a, "both", f"{act} the {wa} {part}", "the index fingertip pushes the button down")]
        return [_step("approach", a, "arm", f"approach the {wa}", reach),
                _step("grasp", a, "hand", f"grasp the {wa}", fingers),
                _step(act, a, "hand", f"{act} the {wa} {part}", "a single finger (or the fingers) actuate the mechanism")]
    if fam.id == "rotate":
        return [_step("approach", a, "arm", f"approach the {wa}", reach),
                _step("grasp", a, "hand", f"grasp the {wa}", fingers),
                _step("rotate", a, "hand", f"rotate the {wa} in hand", "the wrist stays fixed; only fingers move")]
    if fam.id == "flip":
        return [_step("approach", a, "arm", f"approach the {wa}", reach),
                _step("grasp", a, "hand", f"grasp the {wa}", fingers),
                _step("lift", a, "both", f"lift the {wa}", "the arm raises while the fingers keep the grip"),
                _step("rotate", a, "both", f"turn the {wa} upside down",
                      "the wrist turns the held object over; the fingers keep the grip")]
    if fam.id == "pour":
        b = names[1]
        return [_step("approach", a, "arm", f"approach the {wa}", reach),
                _step("grasp", a, "hand", f"grasp the {wa}", fingers),
                _step("move", a, "arm", f"move the {wa} above the {wb}", "transport through free space", target=b),
                _step("rotate", a, "both", f"tilt the {wa} over the {wb}", "wrist rotation with a stable grip", target=b)]
    if fam.id == "push":
        b = names[1]
        return [_step("approach", a, "arm", f"approach the {wa} from behind", reach),
                _step("push", a, "arm", f"push the {wa} toward the {wb}", "the hand slides the object along the table",
                      target=b)]
    raise ValueError(f"unknown family {fam.id}")


SUCCESS = {
    "lift": "the {a} is at least 0.10 m above its start while held by at least three fingertips",
    "place_in": "the {a} rests inside the {b} and no fingertip touches it",
    "stack": "the {a} rests on top of the {b} and stays there for one second",
    "place_on": "the {a} rests on the {b} and no fingertip touches it",
    "flip": "the {a} is held clear of the table with its up axis pointing downward (turned more than 150 degrees)",
    "open": "the {part} joint of the {a} is at least 60% of its range open",
    "close": "the {part} joint of the {a} is within 5% of its closed position",
    "store_in": "the {b} {part} is open and the {a} lies inside the {b}",
    "press": "the {part} of the {a} is displaced past its activation threshold",
    "rotate": "the {a} has turned at least 90 degrees about a vertical axis and is still in the hand",
    "pour": "the {a}'s opening points below horizontal above the {b}",
    "push": "the {a} is within 0.10 m of the {b} and was never lifted more than 0.02 m",
}

TASK_NAMES = {
    "lift": "lift_{a}", "place_in": "put_{a}_in_{b}", "stack": "stack_{a}_on_{b}", "place_on": "put_{a}_on_{b}", "flip": "turn_{a}_upside_down", "open": "open_{a}_{part}",
    "close": "close_{a}_{part}", "store_in": "store_{a}_in_{b}", "press": "actuate_{a}_{part}",
    "rotate": "rotate_{a}_in_hand", "pour": "pour_{a}_into_{b}", "push": "push_{a}_to_{b}",
}


def _scene_names(objs) -> list[str]:
    names: list[str] = []
    for o in objs:
        base = re.sub(r"[^A-Za-z0-9_]", "_", o["id"].rsplit("/", 1)[-1])
        n, k = base, 2
        while n in names:
            n, k = f"{base}_{k}", k + 1
        names.append(n)
    return names


def build_proposal(fam: Family, objs: tuple[dict, ...], rng: np.random.Generator, *,
                   context_obj: dict | None = None, phrasing: int | None = None) -> dict:
    """A complete proposal dict for one family and its role objects."""
    all_objs = objs + ((context_obj,) if context_obj else ())
    names = _scene_names(all_objs)
    fmt = {"a": words(objs[0]), "b": words(objs[1]) if len(objs) > 1 else "",
           "part": part_word(objs[-1]) if fam.id in ("open", "close", "store_in", "press") else ""}
    k = int(rng.integers(len(fam.phrasings))) if phrasing is None else phrasing % len(fam.phrasings)
    env = environment_for(objs)
    description = fam.phrasings[k].format(**fmt)
    steps = family_steps(fam, names, objs)
    roles = [r for r, _ in fam.roles] + (["context"] if context_obj else [])
    n_steps = len(steps)
    obj_entries = []
    for o, n, role in zip(all_objs, names, roles, strict=True):
        props = [f"{'x'.join(f'{s:g}' for s in o['size_m'])} m"]
        if o.get("graspable"):
            props.append("graspable")
        if o.get("container"):
            props.append("container")
        if o.get("articulated_joints"):
            props.append("joints " + ", ".join(j["name"] for j in o["articulated_joints"]))
        obj_entries.append({"name": n, "asset": o["id"], "role": role, "note": "; ".join(props)})
    name_fmt = {"a": names[0], "b": names[1] if len(objs) > 1 else "", "part": fmt["part"].replace(" ", "_")}
    return {
        "task_name": TASK_NAMES[fam.id].format(**name_fmt),
        "description": description,
        "objects": obj_entries,
        "steps": steps,
        "scene_context": {
            "environment": env,
            "complexity": "Basic" if n_steps <= 2 else ("Intermediate" if n_steps <= 4 else "Advanced"),
            "duration": "Short" if n_steps <= 3 else ("Medium" if n_steps <= 4 else "Long"),
            "category": fam.category,
        },
        "spatial_considerations": [
            "every object the hand touches stands within 0.8 m of the robot base, in front of it",
            "small objects keep 0.05 m clearance, large ones 0.1 m; articulated parts have room to swing",
        ],
        "success_criteria": [SUCCESS[fam.id].format(**fmt)],
        "template": fam.id,
    }


# ------------------------------------------------------------------------------------------- proposals


_WORD_RE = re.compile(r"[a-z]+")
_FUNCTION_WORDS = {"the", "a", "an", "of", "to", "it", "its", "and", "on", "in", "by", "so", "as", "with", "into",
                   "from", "over", "upon", "that", "is", "be", "then", "this", "was", "next"}


def content_words(text: str) -> set[str]:
    return {w for w in _WORD_RE.findall(text.lower()) if w not in _FUNCTION_WORDS}


def lexical_overlap(text: str, previous: list[set[str]]) -> float:
    """Mean Jaccard overlap of ``text``'s content words with earlier descriptions (0 = all new words)."""
    if not previous:
        return 0.0
    w = content_words(text)
    return float(np.mean([len(w & p) / max(len(w | p), 1) for p in previous]))


def _ranked(cands, used: list[dict], rng: np.random.Generator):
    """Candidates sorted most-novel first (fewest uses of the family and objects, small random tie-break)."""
    fam_count: dict[str, int] = {}
    asset_count: dict[str, int] = {}
    seen = set()
    for u in used:
        fam_count[u.get("template", "")] = fam_count.get(u.get("template", ""), 0) + 1
        for a in u.get("assets", [])[:2]:  # role objects (a trailing context object matters less)
            asset_count[a] = asset_count.get(a, 0) + 1
        seen.add((u.get("template", ""), tuple(sorted(u.get("assets", [])))))
    scored = []
    for fam, objs in cands:
        ids = [o["id"] for o in objs]
        score = -3.0 * fam_count.get(fam.id, 0) - 4.0 * sum(asset_count.get(i, 0) for i in ids)
        if (fam.id, tuple(sorted(ids))) in seen:
            score -= 50.0
        scored.append((score + float(rng.uniform(0, 2.0)), fam, objs))
    scored.sort(key=lambda t: -t[0])
    return [(f, o) for _, f, o in scored]


def propose(objects: list[dict], *, seed: int, used: list[dict] | None = None,
            avoid_assets: set[str] | None = None, rank: int = 0, phrasing_rank: int = 0) -> dict:
    """One proposal that is novel relative to ``used`` (earlier proposals' template + assets).

    ``rank`` k picks the k-th most novel combination (independent samples explore distinct tasks); the
    phrasing is the one sharing the fewest words with the batch's earlier descriptions.
    """
    rng = np.random.default_rng(seed)
    pool = [o for o in objects if not avoid_assets or o["id"] not in avoid_assets]
    cands = enumerate_candidates(pool)
    if not cands:
        raise ValueError("the object library supports no task family (need graspable objects at least)")
    ranked = _ranked(cands, used or [], rng)
    fam, objs = ranked[min(rank, len(ranked) - 1)]
    ctx = None
    if rng.random() < 0.5:
        extras = [o for o in pool if small_graspable(o) and o["id"] not in {x["id"] for x in objs}]
        if extras:
            ctx = extras[int(rng.integers(len(extras)))]
    # the phrasing whose words overlap least with the batch's earlier descriptions
    previous = [content_words(u.get("description", "")) for u in (used or []) if u.get("description")]
    fmt = {"a": words(objs[0]), "b": words(objs[1]) if len(objs) > 1 else "",
           "part": part_word(objs[-1]) if fam.id in ("open", "close", "store_in", "press") else ""}
    scores = [lexical_overlap(ph.format(**fmt), previous) + float(rng.uniform(0, 0.02)) for ph in fam.phrasings]
    order = np.argsort(scores)
    return build_proposal(fam, objs, rng, context_obj=ctx, phrasing=int(order[min(phrasing_rank, len(order) - 1)]))


# ------------------------------------------------------------------------------------------- placement

ROLE_ORDER = {"articulated": 0, "container": 1, "support": 1, "manipulated": 2, "context": 3}


def _joint_open(j: dict) -> float:
    from dexforge.tasks.directives import OPEN_FRACTION

    lo, hi = j["range"]
    c = j.get("closed", 0.0)
    far = hi if abs(hi - c) >= abs(lo - c) else lo
    return float(c + OPEN_FRACTION * (far - c))


def place_scene(proposal: dict, objects: dict[str, dict], robot: dict, table: dict, *, seed: int,
                joint_requirements: dict[str, str]) -> dict:
    """A scene dict (DESIGN.md schema) placing the proposal's objects by the placement rules."""
    rng = np.random.default_rng(seed)
    ws = pl.Workspace.from_context(robot, table)
    entries = sorted(proposal["objects"], key=lambda e: ROLE_ORDER.get(e.get("role", "context"), 3))
    placed: list[pl.Footprint] = []
    by_name: dict[str, np.ndarray] = {}
    out_objs = []
    target_of = {s["object"]: s.get("target") for s in proposal["steps"] if s.get("target")}
    for e in entries:
        info = objects[e["asset"]]
        size = info["size_m"]
        fp = pl.Footprint(e["name"], np.zeros(2), pl.footprint_radius(size), pl.is_large(size), float(size[2]))
        is_art = bool(info.get("articulated_joints"))
        near = by_name.get(target_of.get(e["name"]) or "")
        if near is None and e.get("role") == "manipulated" and by_name:
            near = next(iter(by_name.values()))
        xy = None
        if is_art:
            fp.fixed = True
            for _ in range(600):
                d = rng.uniform(*pl.FIXED_RING_M)
                cxy = ws.polar(d, rng.uniform(-pl.MAX_BEARING_DEG, pl.MAX_BEARING_DEG))
                if d - size[0] / 2 > 0.72:
                    continue  # the front face (handle) must stay within reach
                cand = fp.moved(cxy)
                cand.half = pl.rotated_half(size, pl.facing_yaw(ws, cxy))
                if ws.admissible(cand) and pl.clear_of(cand, placed):
                    xy, fp.half = cand.xy, cand.half
                    break
        if xy is None:
            xy = pl.find_spot(fp, ws, placed, rng, near=near, near_radius=0.3)
        if xy is None:
            xy = pl.nearest_free_spot(fp.moved(ws.polar(0.5, 0.0)), ws, placed)
        if xy is None:
            xy = ws.polar(0.5, float(rng.uniform(-45, 45)))  # crowded: the critic will sort it out
        fp.xy = np.asarray(xy, dtype=float)
        placed.append(fp)
        by_name[e["name"]] = fp.xy
        if is_art:
            yaw = pl.facing_yaw(ws, fp.xy)
            front = ws.base[:2] - fp.xy
            front /= max(np.linalg.norm(front), 1e-9)
            depth = size[0] / 2
            swing = pl.Footprint(e["name"] + "__swing", fp.xy + front * (depth + 0.15), 0.2, False, 0.0)
            placed.append(swing)
        else:
            yaw = float(rng.uniform(-math.pi, math.pi))
        entry = {
            "name": e["name"], "asset": e["asset"],
            "pos": [round(float(fp.xy[0]), 4), round(float(fp.xy[1]), 4), round(ws.top_z, 4)],
            "quat": pl.yaw_quat(yaw), "scale": 1.0,
        }
        if is_art:
            want = joint_requirements.get(e["name"], "closed")
            entry["joint_state"] = {
                j["name"]: (round(_joint_open(j), 4) if want == "open" else float(j.get("closed", 0.0)))
                for j in info["articulated_joints"]
            }
        out_objs.append(entry)
    order = {e["name"]: i for i, e in enumerate(proposal["objects"])}
    out_objs.sort(key=lambda o: order[o["name"]])
    return {
        "name": proposal["task_name"],
        "instruction": proposal["description"],
        "robot": {"name": robot.get("name", "ur10e_shadow"), "base_pos": list(robot.get("base_pos", [-0.5, 0, 0]))},
        "objects": out_objs,
    }


__all__ = ["FAMILIES", "build_proposal", "place_scene", "propose"]
