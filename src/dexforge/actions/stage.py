"""The trainer's view of the registry: a stage's prior, plan segments, control mode and residual scale.

``rs`` everywhere is a run stage (:class:`~dexforge.recipes.gendexhand.RunStage`: ``name``, ``target``,
``facts``, ``episode_steps``, ``substages``...).
"""

from __future__ import annotations

from dexforge.actions import get_action
from dexforge.control import primitives as P
from dexforge.errors import ConfigError
from dexforge.rewards.stage_info import StageFacts

PRIORS = ("tuned", "generic", "none")
"""``--prior``: the tuned primitive, the primitive without per-task constants, or no prior (PPO alone)."""
ARM_FREE = {"hand": "both", "three_finger": "both", "lift_inspire": "both"}
"""Mode a stage whose prior moves the arm gets instead of a mode that freezes the arm."""


def check_prior(prior) -> str:
    """Normalise ``prior`` (``tuned|generic|none``; ``True``/``False`` = tuned/none)."""
    if prior is True:
        return "tuned"
    if prior is False or prior is None:
        return "none"
    if str(prior) not in PRIORS:
        raise ConfigError(f"unknown prior '{prior}' (use one of {', '.join(PRIORS)})", "prior")
    return str(prior)


def primitive_for(sim, rs, init_q, cfg: P.PrimitiveConfig | None = None, *, prior: str = "tuned") -> P.Primitive:
    """The primitive prior of stage ``rs`` on ``sim`` (``init_q`` [J]: the scene's open-hand targets);
    ``no_subgoal`` stages (``facts.actions``) chain their sub-stages' primitives on a schedule."""
    prior = check_prior(prior)
    if prior == "none":
        raise ConfigError("no prior requested", "prior")
    cfg = cfg or P.PrimitiveConfig()
    if rs.facts.actions:
        return task_sequence(sim, rs, init_q, cfg, prior=prior)
    return _single(sim, rs, rs.facts, init_q, cfg, prior)


def _single(sim, rs, f: StageFacts, init_q, cfg, prior: str) -> P.Primitive:
    spec = get_action(f.action)
    make = spec.prior if prior == "tuned" else spec.generic_prior
    return make(sim, rs, f, init_q, cfg)


def task_sequence(sim, rs, init_q, cfg=None, *, prior: str = "tuned") -> P.Sequence:
    """``no_subgoal`` prior: every sub-stage's primitive on a fixed schedule within ``rs.episode_steps``
    (each action's ``schedule_steps``, scaled down to fit)."""
    cfg = cfg or P.PrimitiveConfig()
    subs = getattr(rs, "substages", None) or [None] * len(rs.facts.actions)
    parts, steps = [], []
    for d, sub in zip(rs.facts.actions, subs, strict=True):
        f = StageFacts(**{k: v for k, v in d.items() if k != "actions"})
        parts.append(_single(sim, sub, f, init_q, cfg, prior))
        steps.append(get_action(f.action).default_config().schedule_steps)
    total = sum(steps)
    if total > rs.episode_steps:
        steps = [max(1, int(s * rs.episode_steps / total)) for s in steps]
    return P.Sequence(sim, parts, steps, cfg)


def plan_segments(rs) -> list:
    """Motion-planning segments of stage ``rs`` (its action's :meth:`~dexforge.actions.base.Action.plan_segments`)."""
    return get_action(rs.facts.action).plan_segments(rs)


def consistent_mode(action: str, mode: str, *, prior: str = "tuned") -> str:
    """The control mode a stage runs in: ``mode`` unless the action's prior moves the palm through the arm
    and ``mode`` freezes the arm (then :data:`ARM_FREE`)."""
    if check_prior(prior) != "none" and get_action(action).prior_moves_arm:
        return ARM_FREE.get(mode, mode)
    return mode


def residual_scale(action: str) -> tuple[float, float]:
    """(arm, other joints) residual at action 1 of an RL stage with ``action``."""
    return tuple(get_action(action).default_config().residual_scale)
