"""Heuristic (offline) answers to ``reward_code``, ``success_code`` and ``obs_code``, from the action registry.

They read the structured stage facts the caller puts in the request ``context`` (``{"facts": ...}``, see
:func:`dexforge.actions.facts.describe_stage`) and answer with the action modules' code
(:mod:`dexforge.actions.codegen`) in a ```python block, like a model would.
"""

from __future__ import annotations

from dexforge.actions import codegen
from dexforge.actions.facts import classify_action
from dexforge.fm.responders import register_responder
from dexforge.fm.types import FMRequest
from dexforge.rewards.stage_info import StageFacts


def _facts(req: FMRequest) -> StageFacts:
    ctx = req.context or {}
    raw = ctx.get("facts")
    if isinstance(raw, dict):
        return StageFacts(**raw)
    instr = str(req.variables.get("stage_instruction", ""))
    return StageFacts(action=classify_action("", instr), object=None)


def _wrap(code: str) -> str:
    return "```python\n" + code.rstrip() + "\n```\n"


@register_responder("reward_code")
def answer_reward(req: FMRequest) -> str:
    return _wrap(codegen.render_reward(_facts(req)))


@register_responder("success_code")
def answer_success(req: FMRequest) -> str:
    return _wrap(codegen.render_success(_facts(req)))


@register_responder("obs_code")
def answer_obs(req: FMRequest) -> str:
    return _wrap(codegen.render_obs(_facts(req)))
