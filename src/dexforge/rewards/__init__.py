"""Env API for model-written code, reward / success / observation code generation with validation on real
batched states and feedback rounds. The offline per-action code lives in the action modules
(:mod:`dexforge.actions`). See ``docs/policy.md``."""

from dexforge.rewards.codegen import (
    CodegenError,
    StageCode,
    StageFunctions,
    StagePrompt,
    extract_weights,
    generate_stage_code,
    load_stage_functions,
    record_states,
)
from dexforge.rewards.env_view import ENV_API, PATTERNS, EnvView, StateSnapshot
from dexforge.rewards.stage_info import StageFacts

__all__ = [
    "ENV_API", "PATTERNS", "CodegenError", "EnvView", "StageCode", "StageFacts", "StageFunctions",
    "StagePrompt", "StateSnapshot", "extract_weights", "generate_stage_code", "load_stage_functions", "record_states",
]
