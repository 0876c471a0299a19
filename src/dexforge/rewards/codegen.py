"""Model-written stage functions: ask, validate on real batched states, feed failures back, load.

For one stage :func:`generate_stage_code` asks three prompts (``reward_code``, ``success_code``,
``obs_code``). Each answer is statically validated by the sandbox, compiled with restricted globals and run
on real states of the stage's batched sim (:class:`~dexforge.rewards.env_view.StateSnapshot` s recorded from
the stage's start states and a few random steps), where the contract checks apply: shapes ``[N]`` /
``[N, D]``, finite values, boolean exclusive ``success``/``fail``, and a time limit per call. A rejection goes
back to the model with the error and the previous code, for at most ``max_rounds`` rounds.
"""

from __future__ import annotations

import ast
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from dexforge.errors import DexforgeError
from dexforge.rewards.env_view import ENV_API, PATTERNS, EnvView, StateSnapshot
from dexforge.rewards.stage_info import StageFacts

KIND_PROMPT = {"reward": "reward_code", "success": "success_code", "obs": "obs_code"}
MAX_CALL_S = 0.25
"""Largest wall time (s) one call of a generated function may take on the validation batch."""
TRIAL_TIMEOUT_S = 20.0
"""Wall limit (s) of the separate-process trial run of one generated function (after its start-up)."""
TRIAL_MEM_MB = 1024
"""Address space (MB) the trial-run child may map beyond the interpreter and numpy/torch."""


class CodegenError(DexforgeError):
    """No acceptable code for a stage after the allowed feedback rounds."""


@dataclass
class StagePrompt:
    """What the prompts of one stage carry."""

    name: str
    """Stage name (directory name of its artifacts)."""
    stage_instruction: str
    """The current stage's instruction."""
    task_description: str
    """The full task."""
    control_joint: str
    """Joints that move in this stage (control mode)."""
    scene_yaml: str
    """The scene configuration (YAML text)."""
    success_text: str = ""
    """The stage's success sentence (from decomposition)."""
    previous_stage_success: str = "none (first stage)"
    """The previous stage's success definition: its sentence and its ``evaluate`` code."""
    facts: StageFacts | None = None
    """Structured facts for the offline responders (request context only)."""


@dataclass
class StageCode:
    """Accepted code of one stage and how it was obtained."""

    reward: str
    success: str
    obs: str
    weights: dict[str, float] = field(default_factory=dict)
    """Reward term weights (the code's ``WEIGHTS`` literal, editable in the stage config)."""
    attempts: dict[str, list[dict[str, Any]]] = field(default_factory=dict)
    """Per kind: one entry per answer (``accepted``, ``reason``)."""

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass
class StageFunctions:
    """The loaded callables of a stage (in-process, sandboxed globals)."""

    reward: Callable
    success: Callable
    obs: Callable
    weights: dict[str, float] = field(default_factory=dict)


def extract_weights(code: str) -> dict[str, float]:
    """The module-level ``WEIGHTS = {...}`` literal of reward code ({} when absent or not a literal)."""
    try:
        tree = ast.parse(code)
    except SyntaxError:
        return {}
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "WEIGHTS" for t in node.targets):
            try:
                value = ast.literal_eval(node.value)
            except (ValueError, TypeError, SyntaxError):
                return {}
            if isinstance(value, dict):
                return {str(k): float(v) for k, v in value.items() if isinstance(v, (int, float))}
    return {}


# ---------------------------------------------------------------------------------------- validation


def record_states(sim, view: EnvView, *, steps: int = 6, seed: int = 0) -> list[StateSnapshot]:
    """Snapshots of ``sim`` now and after ``steps`` random actions (restores the sim state afterwards)."""
    saved = sim.get_state()
    snaps = [StateSnapshot.capture(sim)]
    rng = np.random.default_rng(seed)
    from dexforge.sim.safe_step import safe_step

    for _ in range(steps):
        safe_step(sim, rng.uniform(-1, 1, size=(sim.num_envs, sim.action_dim)))
    snaps.append(StateSnapshot.capture(sim))
    sim.set_state(saved)
    return snaps


def run_checked(kind: str, fn: Callable, view: EnvView, snapshots: Sequence[StateSnapshot], action_dim: int,
                *, max_call_s: float = MAX_CALL_S) -> dict[str, Any]:
    """Call ``fn`` on every snapshot and apply the contract checks; raises ``SandboxRejection``."""
    import torch

    from dexforge.sandbox import SandboxRejection, checks

    summary: dict[str, Any] = {}
    for k, snap in enumerate(snapshots):
        view.set_source(snap)
        n = view.num_envs
        action = torch.from_numpy(np.random.default_rng(k).uniform(-1, 1, (n, action_dim)))
        t0 = time.perf_counter()
        try:
            out = fn(view, action) if kind == "reward" else fn(view)
        except SandboxRejection:
            raise
        except Exception as exc:  # noqa: BLE001 - any error in generated code is a rejection
            raise SandboxRejection(f"calling it on the real batched state (N={n}) raised {type(exc).__name__}: {exc}",
                                   stage="run") from None
        dt = time.perf_counter() - t0
        if dt > max_call_s:
            raise SandboxRejection(f"one call took {dt:.3f} s on N={n} worlds (limit {max_call_s} s); vectorise it",
                                   stage="timeout")
        if kind == "reward":
            checks.check_reward(out, view, action)
            summary["terms"] = sorted(out[1])
        elif kind == "success":
            checks.check_success(out, view)
        else:
            checks.check_obs(out, view)
            summary["obs_dims"] = {k2: int(np.asarray(checks.as_numpy(v)).reshape(n, -1).shape[1]) for k2, v in out.items()}
    return summary


def trial_inputs(kind: str, snap: StateSnapshot, target_pos, target_quat, action_dim: int, seed: int = 0):
    """Arguments of a generated function built inside the trial-run child: an :class:`EnvView` over the real
    batched snapshot ``snap`` (with the stage's target pose) and, for rewards, an action [N, A]."""
    view = EnvView(snap, target_pos=target_pos, target_quat=target_quat)
    if kind != "reward":
        return (view,)
    import torch

    n = int(snap.meta["num_envs"])
    return view, torch.from_numpy(np.random.default_rng(seed).uniform(-1, 1, (n, action_dim)))


def trial_check(kind: str, code: str, snap: StateSnapshot, view: EnvView, action_dim: int) -> None:
    """Run ``code`` once in the sandbox's resource-limited child process on the real state ``snap`` and
    apply the contract check there (``docs/sandbox.md``: trial run first); raises ``SandboxRejection``."""
    import functools

    from dexforge.sandbox import checks, trial_run
    from dexforge.sandbox.programs import get_kind

    k = get_kind(kind)
    tp = None if not view.has_target else np.asarray(view._target_pos, dtype=float).copy()
    tq = None if not view.has_target else np.asarray(view._target_quat, dtype=float).copy()
    chk = {"reward": checks.check_reward, "success": checks.check_success, "obs": checks.check_obs}[kind]
    trial_run(code, k.fn_name, functools.partial(trial_inputs, kind, snap, tp, tq, action_dim),
              timeout_s=TRIAL_TIMEOUT_S, mem_mb=TRIAL_MEM_MB, check=chk, allowed_modules=k.allowed)


def validator(kind: str, view: EnvView, snapshots: Sequence[StateSnapshot], action_dim: int,
              log: list[dict[str, Any]], *, trial: bool = True) -> Callable[[str], None]:
    """A ``validate(code)`` for :func:`dexforge.fm.ask_code` that records each verdict in ``log``: static
    checks, then (``trial``) one run in the sandbox's separate, resource-limited process on the first real
    snapshot, then the in-process run on every snapshot."""
    from dexforge.sandbox import SandboxRejection, compile_program

    def validate(code: str) -> None:
        try:
            fn = compile_program(code, kind)
            if trial:
                trial_check(kind, code, snapshots[0], view, action_dim)
            summary = run_checked(kind, fn, view, snapshots, action_dim)
        except SandboxRejection as exc:
            log.append({"accepted": False, "stage": exc.stage, "reason": exc.reason, "code": code})
            raise
        log.append({"accepted": True, "summary": summary, "code": code})

    return validate


# ------------------------------------------------------------------------------------------ generation


def prompt_variables(kind: str, p: StagePrompt) -> dict[str, str]:
    env_api = ENV_API + "\n" + PATTERNS
    v = {"env_api": env_api, "task_description": p.task_description, "stage_instruction": p.stage_instruction}
    if kind == "reward":
        v.update(control_joint=p.control_joint, scene_yaml=p.scene_yaml,
                 previous_stage_success=p.previous_stage_success, stage_success=p.success_text or "not given")
    elif kind == "success":
        v.update(scene_yaml=p.scene_yaml, previous_stage_success=p.previous_stage_success,
                 stage_success=p.success_text or "not given")
    return v


def generate_stage_code(client, prompt: StagePrompt, sim, view: EnvView, *, max_rounds: int = 3,
                        snapshots: Sequence[StateSnapshot] | None = None, trial: bool = True) -> StageCode:
    """Ask, validate on real states of ``sim`` (the stage's start states) and return the accepted code.

    ``trial``: every answer first runs once in the sandbox's separate process (:func:`trial_check`) before
    any in-process call (a few seconds per answer: the child imports torch).

    Raises :class:`CodegenError` naming the kind and the last rejection reason when a kind exhausts its
    ``max_rounds`` answers.
    """
    from dexforge.fm import FMParseError, ask_code

    snaps = list(snapshots) if snapshots is not None else record_states(sim, view)
    context = {"facts": prompt.facts.to_dict()} if prompt.facts is not None else None
    out: dict[str, str] = {}
    attempts: dict[str, list[dict[str, Any]]] = {}
    for kind, pid in KIND_PROMPT.items():
        log: list[dict[str, Any]] = []
        attempts[kind] = log
        try:
            out[kind] = ask_code(client, pid, prompt_variables(kind, prompt),
                                 validate=validator(kind, view, snaps, sim.action_dim, log, trial=trial),
                                 max_attempts=max_rounds, context=context)
        except FMParseError as exc:
            raise CodegenError(
                f"stage '{prompt.name}': no acceptable {kind} code after {max_rounds} round(s); last error: "
                f"{exc.reason}. Retry with another model (--llm) or more rounds"
            ) from None
    view.set_source(sim)
    return StageCode(out["reward"], out["success"], out["obs"], extract_weights(out["reward"]),
                     {k: [{kk: vv for kk, vv in e.items() if kk != "code"} for e in v] for k, v in attempts.items()})


def load_stage_functions(code: StageCode, weights: dict[str, float] | None = None) -> StageFunctions:
    """Compile accepted code for the hot loop; ``weights`` (config) override the code's ``WEIGHTS``."""
    from dexforge.sandbox import compile_program

    w = dict(code.weights)
    w.update(weights or {})
    return StageFunctions(compile_program(code.reward, "reward"), compile_program(code.success, "success"),
                          compile_program(code.obs, "obs"), w)
