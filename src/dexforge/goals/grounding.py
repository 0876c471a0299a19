"""CoDex semantic grounding: tool choice, activation / effect points in words, pixels, then 3D.

1. ``functional_object`` names the tool for the task among the library's functional objects;
2. ``activation_point`` / ``effect_point`` describe, in words, where a finger moves the mechanism and where
   the tool acts on the world;
3. ``pointing`` turns each description into a pixel (u, v) on each grounding view (RGB);
4. the pixel is unprojected with that view's depth render onto the object's surface
   (:func:`dexforge.render.unproject.surface_point`): 3D point + outward normal; the actuation direction is
   ``d = -normal``. Answers that leave the image or land off the tool (segmentation) are rejected; the view
   with the most confident valid answer wins.

Model output is untrusted: brackets and JSON are parsed defensively and re-asked with the error.
The offline ``heuristic`` backend answers from the objects' annotated sites (``goals.responders``), so the
whole pixel -> depth -> 3D path runs and is compared with the ground-truth sites (:attr:`Grounding.errors`).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import mujoco
import numpy as np

from dexforge.errors import RenderError
from dexforge.fm import FMParseError, ask_json
from dexforge.render.unproject import Camera, SurfacePoint, camera_at, project, ray_point, surface_point

VISIBLE_TOL = 0.005
"""Metres: an annotated point is visible in a view when the depth render at its pixel is this close to it."""

_ANGLE = re.compile(r"<([^<>]{1,200})>")


def display_name(object_id: str) -> str:
    """``functional/hot_glue_gun`` -> ``hot glue gun``."""
    return object_id.rsplit("/", 1)[-1].replace("_", " ")


def parse_bracketed(text: str) -> str:
    """The first ``<...>`` answer of a reply (stripped, lower case); ValueError when there is none."""
    m = _ANGLE.search(text)
    if not m or not m.group(1).strip():
        raise ValueError("no answer inside angle brackets; reply like <the trigger below the nozzle>")
    return m.group(1).strip().lower()


def _ask_bracketed(client, prompt_id, variables, context, check=None, max_attempts: int = 3) -> str:
    feedback, last = None, ""
    for attempt in range(max_attempts):
        reply = client.ask(prompt_id, variables, context=context, attempt=attempt, feedback=feedback)
        last = reply.text
        try:
            ans = parse_bracketed(reply.text)
            if check is not None:
                check(ans)
            return ans
        except ValueError as exc:
            feedback = f"{exc}\n\nYour previous reply was:\n{reply.text[:2000]}"
    raise FMParseError(f"prompt '{prompt_id}': no valid answer after {max_attempts} attempts; last reply: {last!r}",
                       reason="bad answer", last_reply=last, attempts=max_attempts)


def choose_tool(client, task: str, tools: dict[str, dict], image=None) -> str | None:
    """Registry id of the tool for ``task`` among ``tools`` (id -> prompt dict), or None when the model
    says none fits (``<none>``). An answer naming no listed tool is re-asked with the list."""
    names = {display_name(i): i for i in tools}
    objects = [{**d, "name": display_name(i)} for i, d in tools.items()]

    def check(ans: str) -> None:
        if ans != "none" and not any(n in ans or ans in n for n in names):
            raise ValueError(f"'{ans}' is not one of the available objects: {', '.join(sorted(names))}")

    ans = _ask_bracketed(client, "functional_object", {"task": task}, {"objects": objects}, check)
    if ans == "none":
        return None
    return next(i for n, i in sorted(names.items(), key=lambda kv: -len(kv[0])) if n in ans or ans in n)


def annotations(model: mujoco.MjModel, data: mujoco.MjData, obj) -> dict[str, dict]:
    """Annotated activation / effect points of a built functional object: text, world point, outward normal."""
    info = obj.info
    name = display_name(info.id)
    joint = info.joints[0] if info.joints else None
    handle = (joint.handle or joint.name).replace("_link", "").replace("_", " ") if joint else "mechanism"
    sid = obj.site_ids
    press = data.site_xmat[sid["actuation_dir"]].reshape(3, 3)[:, 2]
    axis = data.site_xmat[sid["functional_axis"]].reshape(3, 3)[:, 2]
    return {
        "activation": {"text": f"the {handle} of the {name}", "point": data.site_xpos[sid["activation"]].tolist(),
                       "normal": (-press).tolist()},
        "effect": {"text": f"the outlet of the {name}", "point": data.site_xpos[sid["effector"]].tolist(),
                   "normal": axis.tolist()},
    }


@dataclass
class PointAnswer:
    """One grounded description."""

    description: str
    view: str
    uv: tuple[int, int]
    confidence: float
    surface: SurfacePoint


@dataclass
class Grounding:
    """Where the finger presses and where the tool acts, in the world and in the object's frame."""

    tool: str
    """Registry id of the chosen functional object."""
    activation: PointAnswer
    effect: PointAnswer
    p_act_obj: np.ndarray  # [3] activation point, object frame
    d_act_obj: np.ndarray  # [3] actuation direction (-normal), object frame
    p_eff_obj: np.ndarray  # [3] effect point, object frame
    errors: dict[str, float] = field(default_factory=dict)
    """Against the annotated sites: ``activation_mm``, ``effect_mm``, ``direction_deg``."""

    def as_dict(self) -> dict:
        def pa(a: PointAnswer) -> dict:
            return {"description": a.description, "view": a.view, "uv": list(a.uv), "confidence": a.confidence,
                    "point": a.surface.point.round(5).tolist(), "normal": a.surface.normal.round(4).tolist()}

        return {"tool": self.tool, "activation": pa(self.activation), "effect": pa(self.effect),
                "p_act_obj": self.p_act_obj.round(5).tolist(), "d_act_obj": self.d_act_obj.round(4).tolist(),
                "p_eff_obj": self.p_eff_obj.round(5).tolist(), "errors": self.errors}


def _point(client, renderer, data, cam_name, description, notes, owner_geoms) -> PointAnswer | None:
    model = renderer.model
    s = renderer.settings
    rgb = renderer.rgb(data, cam_name)
    depth = renderer.depth(data, cam_name)
    seg = renderer.segmentation(data, cam_name)
    cam: Camera = camera_at(model, data, cam_name, s.width, s.height)

    def check(ans) -> None:
        pts = ans.get("points") if isinstance(ans, dict) else None
        if not isinstance(pts, list):
            raise ValueError('answer must be {"points": [[x, y]], "confidence": c}')
        for p in pts[:1]:
            if not (isinstance(p, (list, tuple)) and len(p) == 2 and 0 <= float(p[0]) < s.width
                    and 0 <= float(p[1]) < s.height):
                raise ValueError(f"point {p} is not inside the {s.width}x{s.height} image")

    uv_n, d_n = project(cam, np.asarray([n["point"] for n in notes]))
    for n, (u, v), dn in zip(notes, uv_n, d_n, strict=True):  # what the offline expert "sees" at each point
        ui, vi = int(round(u)), int(round(v))
        inside = 0 <= ui < s.width and 0 <= vi < s.height
        n["visible"] = bool(inside and abs(float(depth[vi, ui]) - float(dn)) < VISIBLE_TOL)
    ans = ask_json(client, "pointing", {"description": description, "image_width": s.width,
                                        "image_height": s.height}, images=[rgb], validate=check,
                   context={"annotations": notes, "camera": cam.as_dict()})
    if not ans["points"]:
        return None
    uv = (int(round(float(ans["points"][0][0]))), int(round(float(ans["points"][0][1]))))
    sp = None
    if int(seg[uv[1], uv[0]]) in owner_geoms:
        try:
            sp = surface_point(cam, depth, seg, uv)
        except RenderError:
            sp = None
    if sp is None:  # hidden behind the table or another object: cast the pixel's ray onto the moving geoms
        sp = ray_point(model, data, cam, uv, static=False)
        if sp is None or sp.geom not in owner_geoms:
            return None  # the pixel is not on the tool in this view: try another view
    return PointAnswer(description, cam_name, uv, float(ans.get("confidence", 0.0)), sp)


def _best(client, renderer, data, views, description, notes, owner_geoms, what) -> PointAnswer:
    found = [a for v in views if (a := _point(client, renderer, data, v, description, notes, owner_geoms))]
    if not found:
        raise RenderError(f"no grounding view shows '{description}' ({what}) on the tool; views: {', '.join(views)}")
    return max(found, key=lambda a: a.confidence)


def _to_obj(data, body_id: int, p: np.ndarray, vec: bool = False) -> np.ndarray:
    r = data.xmat[body_id].reshape(3, 3)
    return r.T @ (p if vec else p - data.xpos[body_id])


def ground(client, task: str, built, data: mujoco.MjData, renderer, tool_name: str, views: list[str]) -> Grounding:
    """Describe and point at the activation and effect points of scene object ``tool_name``, unproject them."""
    obj = built.object(tool_name)
    model = built.model
    name = display_name(obj.info.id)
    notes = annotations(model, data, obj)
    text = {k: v["text"] for k, v in notes.items()}
    act_desc = _ask_bracketed(client, "activation_point", {"task": task, "object_name": name}, text)
    eff_desc = _ask_bracketed(client, "effect_point", {"task": task, "object_name": name}, text)
    owner = {int(g) for g in range(model.ngeom) if int(model.geom_bodyid[g]) in set(obj.body_ids.tolist())}
    nl = [dict(v) for v in notes.values()]
    act = _best(client, renderer, data, views, f"{act_desc} of the {name}" if name not in act_desc else act_desc,
                nl, owner, "activation point")
    eff = _best(client, renderer, data, views, f"{eff_desc} of the {name}" if name not in eff_desc else eff_desc,
                nl, owner, "effect point")
    b = obj.body_id
    gt_dir = -np.asarray(notes["activation"]["normal"])
    cosang = float(np.clip(act.surface.direction @ gt_dir, -1, 1))
    errors = {
        "activation_mm": round(1000 * float(np.linalg.norm(act.surface.point - notes["activation"]["point"])), 2),
        "effect_mm": round(1000 * float(np.linalg.norm(eff.surface.point - notes["effect"]["point"])), 2),
        "direction_deg": round(float(np.degrees(np.arccos(cosang))), 2),
    }
    return Grounding(obj.info.id, act, eff, _to_obj(data, b, act.surface.point),
                     _to_obj(data, b, act.surface.direction, vec=True), _to_obj(data, b, eff.surface.point), errors)


__all__ = ["Grounding", "PointAnswer", "annotations", "choose_tool", "display_name", "ground", "parse_bracketed"]
