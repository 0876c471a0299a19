"""Offline (heuristic-backend) answers for the CoDex prompts.

Each responder reads only the structured ``context`` its caller in :mod:`dexforge.goals` passes (library
metadata, annotated points, camera, candidate geometry) and answers in the format the prompt asks of a VLM:

* ``functional_object`` -- the library tool whose name, description and affordances best match the task's
  verbs (a verb lexicon: "mist the plant" -> spray; unknown -> ``<none>``);
* ``activation_point`` / ``effect_point`` -- the annotated mechanism / effector part, in words;
* ``pointing`` -- projects the annotated 3D point named by the description into the camera; its confidence
  is how squarely the annotated surface faces the camera (0 when it faces away or leaves the image);
* ``goal_score`` -- the geometric scorer: effect point's distance to the target, effect direction towards
  the target, table penetration, uprightness (:func:`dexforge.goals.scoring.geometric_score`);
* ``goal_propose`` -- samples the next candidates around the best-scored ones of the history.
"""

from __future__ import annotations

import json
import re

import numpy as np

from dexforge.fm import FMRequest, register_responder

VERBS: dict[str, tuple[str, ...]] = {
    "spray": ("spray", "mist", "spritz", "squirt", "wet", "water", "sprinkle water", "moisten"),
    "light": ("illuminate", "light", "shine", "lamp", "torch", "beam", "bright", "lit "),
    "air": ("blow", "dust", "clean", "air", "puff", "debris", "crumbs"),
    "glue": ("glue", "stick", "bond", "adhesive", "attach", "join"),
    "salt": ("salt", "season", "grind", "pepper", "sprinkle"),
}
"""Task-verb families: a family is in play when any of its words is in the task, and each object scores by
how many of that family's words appear in its name, description and affordances."""


def _ctx(req: FMRequest) -> dict:
    if not req.context:
        raise ValueError(f"prompt '{req.prompt_id}': the offline responder needs the structured context that "
                         "dexforge.goals passes; call it through dexforge.goals, not directly")
    return req.context


def tool_scores(task: str, objects: list[dict]) -> dict[str, float]:
    """Object name -> match score of ``task`` against its text (used by ``functional_object``)."""
    t = f" {task.lower()} "
    families = [words for words in VERBS.values() if any(w in t for w in words)]
    out = {}
    for o in objects:
        text = " ".join([o["name"], o.get("description", ""), " ".join(o.get("affordances", ()))]).lower()
        out[o["name"]] = float(sum(text.count(w) for words in families for w in words))
    return out


@register_responder("functional_object")
def answer_functional_object(req: FMRequest) -> str:
    scores = tool_scores(str(req.variables.get("task", "")), _ctx(req)["objects"])
    best = max(scores, key=scores.get, default=None)
    return f"<{best}>" if best is not None and scores[best] > 0 else "<none>"


@register_responder("activation_point")
def answer_activation_point(req: FMRequest) -> str:
    return f"<{_ctx(req)['activation']}>"


@register_responder("effect_point")
def answer_effect_point(req: FMRequest) -> str:
    return f"<{_ctx(req)['effect']}>"


def _words(s: str) -> set[str]:
    return set(re.findall(r"[a-z]+", s.lower())) - {"the", "of", "a", "an", "on", "at", "where", "to", "is"}


@register_responder("pointing")
def answer_pointing(req: FMRequest) -> str:
    """Project the annotation that best matches the description; confidence = facing cosine."""
    from dexforge.render.unproject import Camera, project

    ctx = _ctx(req)
    desc = _words(str(req.variables.get("description", "")))
    notes = ctx["annotations"]
    best = max(notes, key=lambda a: len(desc & _words(a["text"])))
    if not desc & _words(best["text"]):
        return json.dumps({"points": [], "confidence": 0})
    cam = Camera.from_dict(ctx["camera"])
    uv, depth = project(cam, np.asarray(best["point"])[None])
    u, v = uv[0]
    facing = float(np.dot(best["normal"], cam.pos - np.asarray(best["point"])) /
                   np.linalg.norm(cam.pos - np.asarray(best["point"])))
    if depth[0] <= 0 or not (0 <= u < cam.width and 0 <= v < cam.height):
        return json.dumps({"points": [], "confidence": 0})
    # facing away or hidden: still point where it must be, with a low confidence (a guess)
    conf = facing if best.get("visible", True) and facing > 0 else 0.05 * (1.0 + facing)
    return json.dumps({"points": [[round(float(u), 1), round(float(v), 1)]], "confidence": round(conf, 3)})


@register_responder("goal_score")
def answer_goal_score(req: FMRequest) -> str:
    from dexforge.goals.scoring import geometric_score

    ctx = _ctx(req)
    out = {}
    for i, cand in enumerate(ctx["candidates"], start=1):
        s, desc = geometric_score(cand, ctx["weights"])
        out[str(i)] = {"score": round(s, 4), "description": desc}
    return json.dumps(out)


@register_responder("goal_propose")
def answer_goal_propose(req: FMRequest) -> str:
    """New (yaw, pitch, roll, tx, ty, tz) around the best of the history, spread shrinking per round."""
    ctx = _ctx(req)
    k = int(req.variables.get("num_candidates", 10))
    hist = sorted(ctx["history"], key=lambda h: -h["score"])
    rng = np.random.default_rng(int(ctx.get("seed", 0)) * 1000 + int(req.variables.get("try_index", 1)))
    shrink = 0.6 ** (int(req.variables.get("try_index", 1)) - 1)
    keys = ("yaw", "pitch", "roll", "tx", "ty", "tz")
    scale = np.array([30.0, 30.0, 30.0, 0.05, 0.05, 0.05]) * shrink
    elites = hist[: max(1, len(hist) // 3)] or [dict.fromkeys(keys, 0.0)]
    out = {}
    for i in range(k):
        base = np.array([elites[i % len(elites)][key] for key in keys], float)
        x = base + rng.normal(0.0, scale)
        out[str(i + 1)] = {**{key: round(float(val), 4) for key, val in zip(keys, x, strict=True)},
                           "reasoning": "perturbed around a high-scoring candidate"}
    return json.dumps(out)
