"""GenDexHand run options and the stages each mode runs (:func:`mode_stages`); the task runner that uses them is
:mod:`dexforge.recipes.gendexhand`. Modes (:data:`MODES`): ``no_subgoal`` (one RL problem over the whole task),
``subgoals`` (one per stage, every joint free), ``freeze_dofs`` (one per stage, the stage's ``control_joint``),
``motion_planning`` (default: planner stages plan, RL stages as in ``freeze_dofs``)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from dexforge.actions.facts import describe_stage
from dexforge.actions.stage import consistent_mode
from dexforge.errors import ConfigError, DexforgeError
from dexforge.learn.ppo import PPOConfig
from dexforge.rewards.stage_info import StageFacts

MODES = ("no_subgoal", "subgoals", "freeze_dofs", "motion_planning")
STAGE_STEPS = 200
"""Control steps per subtask (GenDexHand: 200 at 20 Hz)."""
TASK_STEPS = 400
"""Control steps of the whole task without decomposition (GenDexHand: 400)."""
EVAL_RESET_OFFSET = 500_000
"""Reset-seed offset of evaluation episodes (the training start pool uses offset 0: held-out worlds)."""
COLLECT_RESET_OFFSET = 1_000_000
"""Reset-seed offset of collection episodes (each batch continues from the episodes tried so far)."""


class PolicyError(DexforgeError):
    """Training / evaluation of a task cannot proceed (no stages, missing models, empty start pool)."""


class StageFailedError(PolicyError):
    """A stage succeeded in none of its start worlds: the run stops (``stage``, ``reason``, ``hint``)."""

    def __init__(self, stage: str, reason: str, hint: str):
        self.stage, self.reason, self.hint = stage, reason, hint
        super().__init__(f"stage '{stage}' succeeded in no world: {reason}. Try: {hint}")


@dataclass
class TrainOptions:
    """Options of ``dexforge train`` (and the train step of ``dexforge run``)."""

    mode: str = "motion_planning"
    """One of :data:`MODES`."""
    timesteps: int = 40_000
    """PPO env steps per RL stage (``no_subgoal``: for its single stage, times the number of task stages)."""
    num_envs: int = 32
    """Parallel worlds."""
    seed: int = 0
    llm: str | None = None
    """Model backend spec (``heuristic`` offline default)."""
    max_rounds: int = 3
    """Answers per generated function before giving up (feedback rounds)."""
    pool_episodes: int = 64
    """Rollouts of each trained stage that produce the next stage's start states."""
    resume: bool = False
    """Continue: reuse accepted code, continue PPO models and their step counts."""
    progress: bool = True
    """Progress bar during PPO (progress lines on stderr for every stage either way, see ``log``)."""
    log: bool = True
    """Print one progress line per stage step (code, planning, PPO, pool rollouts) to stderr, flushed, so
    progress shows when stdout is not a terminal."""
    ppo: PPOConfig = field(default_factory=PPOConfig)
    weights: dict[str, dict[str, float]] = field(default_factory=dict)
    """Per stage name: reward term weights overriding the code's ``WEIGHTS``."""
    prior: str = "tuned"
    """``tuned``: RL stages act as a bounded joint residual on the action's tuned primitive
    (:func:`dexforge.actions.stage.primitive_for`; ``no_subgoal``: the primitives chained on a schedule; zero
    residual = the primitive); ``generic``: on the primitive without per-task constants; ``none``: PPO alone
    (``True``/``False`` are read as tuned/none)."""
    residual_scale: tuple[float, float] | None = None
    """Residual at action 1 (rad) for (arm joints, other joints); None: each action's
    ``default_config().residual_scale``."""
    ee_control: bool = False
    """Without a prior: RL stages that move the arm act in palm-space deltas (``ee_delta``, IK per step)
    instead of joint deltas; hand-only stages always use joint deltas."""
    trial_run: bool = True
    """Every generated function first runs once in the sandbox's separate, resource-limited process on a real
    state before it runs in-process (``docs/sandbox.md``); costs a few seconds per function (torch import)."""
    stage_steps: int = STAGE_STEPS
    """Control steps of one stage episode (``no_subgoal``: twice this for the whole task); small values are for
    smoke tests."""
    plan_reuse: bool = True
    """Motion-planning stages shift a stored plan onto a randomized world whose start and goal are close
    (:mod:`dexforge.learn.plan_reuse`, collision-checked) instead of planning every world from scratch."""


@dataclass
class RunStage:
    """A stage as a mode runs it."""

    name: str
    instruction: str
    method: str
    control_mode: str
    episode_steps: int
    success_text: str
    target: dict[str, Any] | None
    facts: StageFacts
    substages: list[RunStage] | None = None
    """``no_subgoal``: the task's stages (their targets build the whole-task primitive schedule)."""
    pregrasp: bool = True
    """An approach stage followed by a grasp: its goal is the grasp pose. An approach with nothing to grasp
    next (e.g. "reach above the apple") goes to its own target pose."""


def _pregrasp_flags(facts: list[StageFacts]) -> list[bool]:
    return [k + 1 < len(facts) and facts[k + 1].action == "grasp" for k in range(len(facts))]


def mode_stages(cfg, mode: str, sim, *, prior: str = "tuned", stage_steps: int = STAGE_STEPS) -> list[RunStage]:
    """The stages ``mode`` runs for the task ``cfg`` (SceneConfig with ``stages``).

    An RL stage whose prior moves the palm through the arm never runs in a mode that freezes the arm
    (:func:`~dexforge.actions.stage.consistent_mode`: ``hand`` / ``three_finger`` become ``both``)."""
    if mode not in MODES:
        raise ConfigError(f"unknown mode '{mode}' (modes: {', '.join(MODES)})", "mode")
    if not cfg.stages:
        raise PolicyError("the task has no stages; generate it with `dexforge generate` (decomposition)")
    facts = [describe_stage(st, cfg, sim=sim) for st in cfg.stages]
    if mode == "no_subgoal":
        last = cfg.stages[-1]
        whole = StageFacts(**{**facts[-1].to_dict(), "actions": [f.to_dict() for f in facts], "has_target": False})
        subs = [RunStage(st.name or st.instruction, st.instruction, "RL", "both", stage_steps, str(st.success or ""),
                         st.target, f, pregrasp=pg)
                for st, f, pg in zip(cfg.stages, facts, _pregrasp_flags(facts), strict=True)]
        return [RunStage("task", cfg.instruction or "; ".join(s.instruction for s in cfg.stages), "RL", "both",
                         stage_steps * TASK_STEPS // STAGE_STEPS, str(last.success or ""), None, whole, subs)]
    out = []
    for st, f, pg in zip(cfg.stages, facts, _pregrasp_flags(facts), strict=True):
        method = st.method if mode == "motion_planning" else "RL"
        control = "both" if mode == "subgoals" else st.control_joint
        if method == "RL":
            control = consistent_mode(f.action, control, prior=prior)
        out.append(RunStage(st.name or st.instruction, st.instruction, method, control, stage_steps,
                            str(st.success or ""), st.target, f, pregrasp=pg))
    return out
