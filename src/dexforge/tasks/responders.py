"""Offline (heuristic-backend) answers for the task-generation prompts.

Each responder reads only the structured ``context`` the caller passes (library metadata, scene config,
check results, seed) and answers in the format the prompt asks of a real model:

* ``task_propose`` — an affordance-based generator (families x compatible objects), seeded, novel
  relative to the batch so far (``context.used``);
* ``task_propose_instruction`` — expands the instruction without over-expanding it, substituting the
  nearest library object when the named one is missing (and saying so);
* ``scene_config`` — the placement solver; ``request.sample`` selects an independent layout;
* ``scene_critique`` — the geometric critic: failed checks of the simulated scene -> directives;
* ``task_decompose`` — rule-based stages with motion-planning targets relative to scene objects.
"""

from __future__ import annotations

import yaml

from dexforge.fm import FMRequest, register_responder

PHRASINGS_PER_TASK = 3
"""Samples per (family, objects) combination: its 3 wordings least like the batch so far."""


def _yaml_block(obj) -> str:
    return "```yaml\n" + yaml.safe_dump(obj, sort_keys=False, width=100) + "```\n"


def _ctx(req: FMRequest) -> dict:
    if not req.context:
        raise ValueError(f"prompt '{req.prompt_id}': the offline responder needs the structured context the "
                         "dexforge.tasks functions pass; call it through dexforge.tasks, not directly")
    return req.context


@register_responder("task_propose")
def answer_task_propose(req: FMRequest) -> str:
    from dexforge.tasks.generator import propose

    ctx = _ctx(req)
    seed = int(ctx.get("seed", 0)) * 7919 + int(req.attempt) * 104729
    avoid = set(ctx.get("unavailable", ()))
    # independent samples: the next most novel combinations, each in its PHRASINGS least-overlapping wordings
    k = int(req.sample)
    return _yaml_block(propose(ctx["objects"], seed=seed, used=ctx.get("used", []), avoid_assets=avoid,
                               rank=k // PHRASINGS_PER_TASK, phrasing_rank=k % PHRASINGS_PER_TASK))


@register_responder("task_propose_instruction")
def answer_task_propose_instruction(req: FMRequest) -> str:
    from dexforge.tasks.instruction import InstructionRefused, expand_instruction, refusal_dict

    ctx = _ctx(req)
    instruction = str(req.variables.get("instruction") or ctx.get("instruction", ""))
    seed = int(ctx.get("seed", 0)) + int(req.attempt) * 104729
    try:
        return _yaml_block(expand_instruction(instruction, ctx["objects"], seed=seed))
    except InstructionRefused as exc:  # the prompt's refusal format: the caller raises with the word named
        return _yaml_block(refusal_dict(exc))


@register_responder("scene_config")
def answer_scene_config(req: FMRequest) -> str:
    from dexforge.tasks.generator import place_scene

    ctx = _ctx(req)
    seed = int(ctx.get("seed", 0)) * 31 + int(req.sample) * 1009 + int(req.attempt) * 7
    scene = place_scene(ctx["proposal"], ctx["objects"], ctx["robot"], ctx.get("table", {}), seed=seed,
                        joint_requirements=ctx.get("joint_requirements", {}))
    return _yaml_block(scene)


@register_responder("scene_critique")
def answer_scene_critique(req: FMRequest) -> str:
    from dexforge.scene.io import parse_scene_dict
    from dexforge.tasks.checks import SceneReport
    from dexforge.tasks.critic import critique, describe_issues

    ctx = _ctx(req)
    cfg = parse_scene_dict(ctx["scene"])
    report = SceneReport.from_dict(ctx["checks"])
    directives = critique(cfg, report, ctx.get("joint_requirements", {}), stage_targets=ctx.get("stage_targets"))
    issues = describe_issues(report)
    lines = ["Scene observation: judged from the simulated scene's geometry "
             f"({len(report.checks)} checks, {len(issues)} failed)."]
    lines.append("Identified issues:")
    lines += [f"- {i}" for i in issues] or ["No obvious issues found."]
    body = "\n".join(str(d) for d in directives) if directives else "none"
    return "\n".join(lines) + "\n\nCorrections:\n```directives\n" + body + "\n```\n"


@register_responder("task_decompose")
def answer_task_decompose(req: FMRequest) -> str:
    from dexforge.tasks.decompose import offline_stages

    ctx = _ctx(req)
    stages = offline_stages(ctx["proposal"], ctx["scene"], ctx["objects"], ctx["robot"])
    return _yaml_block({"stages": stages})
