"""The kinds of model-written programs, their contracts, and a one-call accept/reject check."""

from __future__ import annotations

import functools
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from dexforge.sandbox import checks, synthetic
from dexforge.sandbox.errors import SandboxRejection
from dexforge.sandbox.policy import DEFAULT_ALLOWED, NUMPY_ONLY
from dexforge.sandbox.runtime import load_functions
from dexforge.sandbox.trial import _uses_torch, trial_run
from dexforge.sandbox.validate import validate_source


@dataclass(frozen=True)
class ProgramKind:
    """One contract for generated code (DESIGN.md, "Model-written code")."""

    name: str
    """Kind id used by ``dexforge sandbox check --kind``."""
    fn_name: str
    """The function the code must define."""
    arity: int
    """Positional arguments it is called with."""
    allowed: frozenset[str] = DEFAULT_ALLOWED
    """Modules it may import."""
    signature: str = ""
    """Human-readable contract."""


KINDS: dict[str, ProgramKind] = {
    k.name: k
    for k in (
        ProgramKind("reward", "compute_dense_reward", 2, signature="compute_dense_reward(env, action) -> (total [N], terms {name: [N]})"),
        ProgramKind("success", "evaluate", 1, signature='evaluate(env) -> {"success": bool [N], "fail": bool [N]}'),
        ProgramKind("obs", "obs_extra", 1, signature="obs_extra(env) -> {name: [N, D]}"),
        ProgramKind("keypoint", "get_interaction_data", 1, NUMPY_ONLY,
                    "get_interaction_data(keypoint_coordinates) -> (object, keypoint ids, grasp_mode, coordinates) | None"),
        ProgramKind("pose", "get_final_poses", 1, NUMPY_ONLY,
                    "get_final_poses(object_poses) -> (object, grasp_mode, object_poses)"),
        ProgramKind("guidance", "guidance_energy", 2, signature="guidance_energy(traj [B, H, D], ctx) -> energy [B] (differentiable)"),
    )
}


@dataclass
class ProgramCheck:
    """Outcome of :func:`check_program`."""

    accepted: bool
    """True when static validation, the trial run and the output check all passed."""
    kind: str
    """Program kind."""
    reason: str = ""
    """Why it was rejected (empty when accepted); fit to feed back to the model."""
    stage: str = ""
    """Where it failed: static, run, check, timeout, limit, crash, output."""
    elapsed_s: float = 0.0
    """Wall time of the whole check."""
    summary: dict[str, Any] = field(default_factory=dict)
    """A short description of the result (shapes, keys) when accepted."""


def get_kind(kind: str) -> ProgramKind:
    try:
        return KINDS[kind]
    except KeyError:
        raise SandboxRejection(f"unknown program kind '{kind}'; known: {', '.join(KINDS)}") from None


def trial_inputs(kind: str, code: str, *, keypoints: Mapping[str, Any] | None = None,
                 state_spec: Mapping[str, Any] | None = None, seed: int = 0) -> tuple[Any, Callable | None]:
    """(make_args, check) for a kind: picklable callables building the documented synthetic inputs."""
    k = get_kind(kind)
    if kind in ("reward", "success", "obs"):
        backend = "torch" if _uses_torch(validate_source(code, allowed_modules=k.allowed)) else "numpy"
        builder = synthetic.reward_inputs if kind == "reward" else synthetic.env_only_inputs
        make = functools.partial(builder, seed=seed, backend=backend, spec=dict(state_spec or {}) or None)
        chk = {"reward": checks.check_reward, "success": checks.check_success, "obs": checks.check_obs}[kind]
        return make, chk
    if kind == "keypoint":
        kp = dict(keypoints) if keypoints is not None else synthetic.random_keypoints(seed=seed)
        original = synthetic.keypoint_inputs(kp)[0]
        return functools.partial(synthetic.keypoint_inputs, original), functools.partial(
            checks.check_keypoint, original=original)
    if kind == "pose":
        poses = synthetic.random_poses(seed=seed)
        return functools.partial(synthetic.pose_inputs, poses), functools.partial(checks.check_pose, original=poses)
    return functools.partial(synthetic.guidance_inputs, seed=seed), checks.check_guidance


def _summary(result: Any) -> dict[str, Any]:
    def desc(v):
        shape = getattr(v, "shape", None)
        if shape is not None:
            return {"shape": list(shape), "dtype": str(getattr(v, "dtype", ""))}
        if isinstance(v, dict):
            return {str(k): desc(x) for k, x in list(v.items())[:20]}
        if isinstance(v, (list, tuple)):
            return [desc(x) for x in list(v)[:20]]
        return repr(v)[:80]

    return {"result": desc(result)}


def check_program(
    code: str,
    kind: str,
    *,
    keypoints: Mapping[str, Any] | None = None,
    state_spec: Mapping[str, Any] | None = None,
    timeout_s: float = 20.0,
    cpu_s: float = 10.0,
    mem_mb: int = 1024,
    seed: int = 0,
) -> ProgramCheck:
    """Static validation + trial run on synthetic inputs + contract check. Never raises on bad code."""
    t0 = time.monotonic()
    k = get_kind(kind)
    try:
        validate_source(code, required={k.fn_name: k.arity}, allowed_modules=k.allowed)
        make, chk = trial_inputs(kind, code, keypoints=keypoints, state_spec=state_spec, seed=seed)
        result = trial_run(code, k.fn_name, make, timeout_s=timeout_s, cpu_s=cpu_s, mem_mb=mem_mb, check=chk,
                           allowed_modules=k.allowed)
    except SandboxRejection as exc:
        return ProgramCheck(False, kind, exc.reason, exc.stage, time.monotonic() - t0)
    return ProgramCheck(True, kind, "", "", time.monotonic() - t0, _summary(result))


def accept_program(code: str, kind: str, **kwargs: Any) -> None:
    """Like :func:`check_program` but raises :class:`SandboxRejection`: a ready ``validate`` for ``ask_code``."""
    r = check_program(code, kind, **kwargs)
    if not r.accepted:
        raise SandboxRejection(r.reason, stage=r.stage)


def compile_program(code: str, kind: str) -> Callable[..., Any]:
    """The hot-loop callable (in-process, validated). Call :func:`check_program` first."""
    k = get_kind(kind)
    return load_functions(code, {k.fn_name: k.arity}, allowed_modules=k.allowed)[k.fn_name]
