"""The generation part of a run report: what was asked, what was built, and every refine round.

:func:`generation_sections` reads a task directory written by ``dexforge generate`` (``task.yaml``,
``proposal.json``, ``refine.json``, ``renders/round_<k>/``) and returns :class:`dexforge.report.html.Section`
blocks: the user's sentence verbatim next to the model's description and every substitution, then one block per
refine round with its three framed views, the critique text, the directives applied and the failed checks
(kinematic feasibility included). The run report (``recipes``) puts them before its own sections.
"""

from __future__ import annotations

import json
from pathlib import Path


def _load_json(path: Path) -> dict:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}


def generation_sections(task_dir: str | Path) -> list:
    """Report sections for ``task_dir`` (empty list when it holds no generation record)."""
    from dexforge.report.html import Section
    from dexforge.scene.io import load_scene

    task_dir = Path(task_dir)
    if not (task_dir / "task.yaml").is_file():
        return []
    cfg = load_scene(task_dir / "task.yaml")
    prop = _load_json(task_dir / "proposal.json")
    lines = [f"instruction (verbatim): {cfg.instruction or '-'}",
             f"task built (model's description): {cfg.description or prop.get('description', '-')}",
             f"robot: {cfg.robot.name}",
             "objects: " + ", ".join(f"{o.name} ({o.asset})" for o in cfg.objects)]
    subs = list(cfg.substitutions) or list(prop.get("substitutions", []))
    lines.append("substitutions: " + ("none" if not subs else ""))
    lines += [f"  - {s}" for s in subs]
    out = [Section("Task: instruction and what was built", text="\n".join(lines),
                   table=[{"stage": s.name, "method": s.method, "control": s.control_joint,
                           "instruction": s.instruction} for s in cfg.stages] or None)]
    refine = _load_json(task_dir / "refine.json")
    for rd in refine.get("rounds", []):
        k = rd.get("round", 0)
        imgs = sorted((task_dir / "renders" / f"round_{k}").glob("*.png"))
        rows = [{"kind": "directive", "object": d.get("object", ""), "what": d.get("text", "")}
                for d in rd.get("directives", [])]
        rows += [{"kind": f"failed check: {c['name']}", "object": c.get("object", ""), "what": c.get("message", "")}
                 for c in rd.get("checks", []) if not c.get("passed", True)]
        verdict = "every check passes" if rd.get("passed") else f"{rd.get('num_failed', len(rows))} check(s) fail"
        text = rd.get("critique") or ("(last round: checked and rendered, no critique asked)" if rd.get("passed")
                                      else rd.get("error", ""))
        out.append(Section(f"Refine round {k}: {verdict}", text=text, images=imgs, table=rows or None))
    if refine.get("infeasible"):
        out.append(Section("Kinematic feasibility: FAILED",
                           text="\n".join(c.get("message", "") for c in refine["infeasible"])))
    return out
