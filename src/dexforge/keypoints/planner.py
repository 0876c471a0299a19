"""The offline expert behind the heuristic keypoint/pose responders: from the instruction and the current
keypoints, the next stage of the plan (or done).

The plan is rebuilt from the current state at every call, so a failed stage is simply planned again from
where the objects are now: (1) when the movers go onto a static reference that another loose object
occupies, push that object aside to the reference's +y end first (IKER's "make room"); (2) each mover in
turn (a left/right pair left first, side by side); a stage is satisfied when the mean distance between the
mover's keypoints and the targets its program computes is under ``tol``. Every stage's target comes from
running the written program itself (the sandbox's in-process loader), so the check and the program cannot
disagree.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dexforge.keypoints.grammar import Goal, goals, parse
from dexforge.keypoints.writer import DONE_PROGRAM, surface_ids, write_program


@dataclass
class Stage:
    """What the planner decided."""

    done: bool
    code: str
    goal: Goal | None
    plan: list[str]
    targets: dict[str, np.ndarray] | None = None


def _run(code: str, kp: dict[str, np.ndarray]):
    from dexforge.sandbox import compile_program

    fn = compile_program(code, "keypoint")
    return fn({k: np.asarray(v, float).copy() for k, v in kp.items()})


def _mean_dist(kp, result) -> float:
    if result is None:
        return 0.0
    _, ids, _, out = result
    return float(np.mean([np.linalg.norm(np.asarray(out[i]) - kp[i]) for i in ids]))


def _by_object(owners: dict[str, str]) -> dict[str, list[str]]:
    of: dict[str, list[str]] = {}
    for i, o in owners.items():
        of.setdefault(o, []).append(i)
    return of


def _occupants(kp, owners, objects, ref: str, movers: list[str]) -> list[str]:
    """Loose objects (not movers) resting on the static reference ``ref``."""
    of = _by_object(owners)
    rids = surface_ids(kp, of[ref])
    r = np.array([kp[i] for i in rids])
    lo, hi, z = r[:, :2].min(0) - 0.06, r[:, :2].max(0) + 0.06, float(np.median(r[:, 2]))
    out = []
    for name, ids in of.items():
        if name in movers or name == ref or objects.get(name, {}).get("static", name == "table"):
            continue
        p = np.array([kp[i] for i in ids])
        c = (p.min(0) + p.max(0)) / 2
        if p[:, 2].min() >= z - 0.02 and np.all(c[:2] >= lo) and np.all(c[:2] <= hi):
            out.append(name)
    return out


def _aside_program(name: str, ref: str, kp, owners, plan, history) -> str:
    of = _by_object(owners)
    rids = surface_ids(kp, of[ref])
    goal = Goal(name, "aside", ref, grasp=False)
    code = write_program(Goal(name, "aligned_with", ref, False), kp, owners, plan=plan, history=history)
    # replace the aligned_with goal line: keep x, slide along +y until the object's centre is over the
    # reference's outermost surface keypoint
    lines = [ln for ln in code.splitlines() if not ln.strip().startswith(("goal =", "rcen =", "rhalf =", "ref ="))]
    at = next(i for i, ln in enumerate(lines) if ln.strip().startswith("for i, off"))
    lines[at:at] = [f"    ref = np.array([kp[i] for i in {[str(i) for i in rids]}])".replace("'", '"'),
                    "    goal = np.array([centre[0], ref[:, 1].max(), base + half[2]])"]
    return "\n".join(lines).replace(Goal(name, "aligned_with", ref, False).describe(), goal.describe()) + "\n"


def next_stage(instruction: str, kp: dict[str, np.ndarray], owners: dict[str, str], objects: dict[str, dict], *,
               tol: float = 0.05, history: str = "") -> Stage:
    """The next stage for ``instruction`` given keypoints ``kp`` (id -> xyz) owned by ``owners`` (id -> object)."""
    kp = {k: np.asarray(v, dtype=float) for k, v in kp.items()}
    meta = {n: dict(objects.get(n, {})) for n in set(owners.values())}
    meta.setdefault("table", {"category": "table", "static": True})
    parsed = parse(instruction, meta)
    gl = goals(parsed)
    plan = [g.describe() for g in gl]
    stages: list[tuple[Goal, str]] = []
    ref = parsed.reference
    occ = []
    if parsed.relation in ("on", "in") and ref is not None and meta.get(ref, {}).get("static"):
        occ = _occupants(kp, owners, meta, ref, parsed.movers)
        if occ:
            plan = [f"push {occ[0]} aside on {ref} to make room", *plan]
            code = _aside_program(occ[0], ref, kp, owners, plan, history)
            stages.append((Goal(occ[0], "aside", ref, False), code))
    for stage_goal, code in stages:
        res = _run(code, kp)
        if _mean_dist(kp, res) >= tol:
            return Stage(False, code, stage_goal, plan, res[3])
    prev = occ[0] if occ else None
    for g in gl:
        beside, sign = None, -1.0
        if g.relation in ("on", "in") and prev is not None:
            beside = prev
        code = write_program(g, kp, owners, plan=plan, history=history, beside=beside, beside_sign=sign)
        res = _run(code, kp)
        if _mean_dist(kp, res) >= tol:
            return Stage(False, code, g, plan, res[3])
        prev = g.mover
    return Stage(True, DONE_PROGRAM.format(history=history or "nothing yet", plan="; ".join(plan)), None, plan)
