"""Env API for model-written code, reward / success / observation code generation with validation on real
batched states and feedback rounds, and offline per-action templates. See ``docs/policy.md``."""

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
from dexforge.rewards.stage_info import ACTIONS, StageFacts, classify_action, describe_stage

__all__ = [
    "ACTIONS", "ENV_API", "PATTERNS", "CodegenError", "EnvView", "StageCode", "StageFacts", "StageFunctions",
    "StagePrompt", "StateSnapshot", "classify_action", "describe_stage", "extract_weights", "generate_stage_code",
    "load_stage_functions", "record_states",
]
