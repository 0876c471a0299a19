"""Validation and limited execution of model-written Python (reward, success, observation, keypoint,
pose and guidance functions). Imports no simulation code.

Layers: :func:`validate_source` (AST allow-list) -> :func:`trial_run` (subprocess with CPU, memory,
file-size and wall limits, on synthetic inputs) -> :func:`load_functions` (in-process callables with
restricted builtins and guarded module proxies, for the hot loop) -> output checks.
"""

from dexforge.sandbox.checks import (
    as_numpy,
    check_dtype,
    check_finite,
    check_guidance,
    check_keypoint,
    check_obs,
    check_outputs,
    check_pose,
    check_reward,
    check_shape,
    check_success,
)
from dexforge.sandbox.errors import SandboxRejection
from dexforge.sandbox.policy import DEFAULT_ALLOWED, NUMPY_ONLY
from dexforge.sandbox.programs import (
    KINDS,
    ProgramCheck,
    ProgramKind,
    accept_program,
    check_program,
    compile_program,
)
from dexforge.sandbox.runtime import load_functions
from dexforge.sandbox.synthetic import SyntheticEnv
from dexforge.sandbox.trial import trial_run
from dexforge.sandbox.validate import validate_source

__all__ = [
    "as_numpy", "check_dtype", "check_finite", "check_guidance", "check_keypoint", "check_obs", "check_outputs",
    "check_pose", "check_reward", "check_shape", "check_success", "SandboxRejection", "DEFAULT_ALLOWED",
    "NUMPY_ONLY", "KINDS", "ProgramCheck", "ProgramKind", "accept_program", "check_program", "compile_program",
    "load_functions", "SyntheticEnv", "trial_run", "validate_source",
]
