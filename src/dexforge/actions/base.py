"""What an atomic action is: the :class:`Action` base every action module subclasses, its typed
:class:`ActionConfig`, the decomposition context :class:`StepContext` and the one registry :data:`ACTIONS`.

An action module (``dexforge/actions/<name>.py``) defines one subclass and registers an instance with
:func:`register`. Everything the action means lives there:

* ``words`` -- the instruction words that name it (:func:`dexforge.actions.facts.classify_action`);
* :meth:`Action.parse` -- the action's facts from the stage's success sentence (thresholds, angles...);
* :meth:`Action.default_config` -- named reward terms with their weights, the default method and control mode
  (consistent with what the prior moves), the residual scale and action space of its RL stages;
* :meth:`Action.terms_source` / :meth:`Action.success_source` / :meth:`Action.obs_source` -- the offline
  reward, success/fail and observation code (plain Python over the ``env`` API, validated by the sandbox like
  model-written code);
* :meth:`Action.prior` / :meth:`Action.generic_prior` -- the primitive prior of an RL stage (tuned and without
  per-task constants);
* :meth:`Action.plan_segments` -- the motion-planning version of the stage;
* :meth:`Action.decompose` -- the stage the offline decomposer writes for a proposal step.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

from dexforge.errors import ConfigError
from dexforge.registry import Registry


@dataclass(frozen=True)
class ActionConfig:
    """Per-action defaults (``Action.default_config()``); a stage may override the weights."""

    weights: dict[str, float] = field(default_factory=dict)
    """Reward term name -> weight (every term the action's reward code returns; penalties carry their sign in
    the term, e.g. ``action`` = -mean(a^2) with a positive weight)."""
    method: str = "RL"
    """Default stage method: ``RL`` (contact-rich) or ``motion_planning`` (collision-free reaching)."""
    control_mode: str = "both"
    """Default control mode (``dexforge.sim.control.MODE_GROUPS``); it frees every joint group the prior
    moves (a prior that moves the palm needs the arm)."""
    residual_scale: tuple[float, float] = (0.02, 0.15)
    """Residual at action 1 (rad or m) on (arm joints, other joints) of RL stages with a prior."""
    action_type: str = "delta"
    """Action space of the RL stage: ``delta`` (joint residuals; required with a prior) or ``ee_delta``."""
    schedule_steps: int = 60
    """Control steps the action gets in the whole-task (``no_subgoal``) schedule of primitives."""

    def with_weights(self, **weights: float) -> ActionConfig:
        return replace(self, weights={**self.weights, **weights})


@dataclass
class StepContext:
    """What the offline decomposer knows about one proposal step (see ``tasks.decompose.offline_stages``)."""

    index: int
    verb: str
    """The proposal's step verb (``rotate``, ``pull``...)."""
    object: str
    """Scene name of the object acted on."""
    target: str | None
    """Destination object of the step, if any."""
    text: str
    """The step's sentence (empty: ``"<action> the <object>"``)."""
    info: dict[str, Any]
    """The object's library entry (``kind``, ``size_m``, ``articulated_joints``, ``activation_joint``...)."""
    size: list[float]
    """Scaled extents (m) of the object."""
    pos: list[float]
    """Scene position of the object."""
    robot: dict[str, Any]
    """Robot facts (``joint_groups``, ``num_fingers``, ``base_pos``)."""
    target_info: dict[str, Any] | None = None
    """The destination's library entry (``target`` given), e.g. whether it is a container."""
    next_verb: str | None = None
    """The verb of the proposal's next step (None for the last): an approach before a press goes above the
    button instead of to a grasp pose."""

    @property
    def word(self) -> str:
        return self.object.replace("_", " ")

    @property
    def joints(self) -> list[dict[str, Any]]:
        return list(self.info.get("articulated_joints") or [])

    @property
    def handle_joint(self) -> str | None:
        return next((j["name"] for j in self.joints if j.get("handle")), None)

    @property
    def articulated(self) -> bool:
        return bool(self.joints) and self.info.get("kind") != "functional"

    @property
    def groups(self) -> set[str]:
        return set(self.robot.get("joint_groups", ()))

    @property
    def n_fingers(self) -> int:
        return int(self.robot.get("num_fingers", 5))


class Action:
    """One atomic action (subclass per module; see the module docstring)."""

    name: str = ""
    words: tuple[str, ...] = ()
    """Instruction phrases that name this action (lower case)."""
    patterns: tuple[str, ...] = ()
    """Regular expressions that name it too ("turn the bottle upside down"); a longer match at the same
    position beats a shorter word."""
    summary: str = ""
    """One line: what the action does (prompts, ``docs/actions.md``)."""
    uses_dest: bool = False
    """The stage has a destination object (found in its success sentence / instruction)."""
    carries: bool = False
    """A motion-planning stage with a target carries the object to it (palm goal = object at the target)."""
    anchor_site: str | None = None
    """The functional site the hand works on (``activation`` for press) instead of the handle/centre."""
    obs_goal: bool = False
    """Observation extras include the object-to-destination vector."""
    obs_rise: bool = False
    """Observation extras include the object's rise above its start."""
    prior_moves_arm: bool = True
    """The tuned prior moves the palm through the arm (its control mode must leave the arm free)."""

    # ----------------------------------------------------------------------------------- configuration
    def default_config(self) -> ActionConfig:
        return ActionConfig()

    def weights(self, facts) -> dict[str, float]:
        """Term weights for a stage with ``facts`` (default: the config's)."""
        return dict(self.default_config().weights)

    # ------------------------------------------------------------------------------------------ facts
    def parse(self, facts, success: str, numbers: dict[str, Any]) -> None:
        """Fill the action's facts from the lower-cased success sentence; ``numbers`` holds what the generic
        parser found: ``percent`` (fraction or None), ``metres`` (list), ``degrees`` (rad or None),
        ``hold_s`` (s or None), ``fingers`` (int or None)."""
        if numbers["percent"] is not None:
            facts.open_fraction = numbers["percent"]
        if numbers["metres"]:
            facts.distance = numbers["metres"][0]
        if numbers["degrees"] is not None:
            facts.angle = numbers["degrees"]
        if numbers["hold_s"] is not None:
            facts.hold_s = numbers["hold_s"]
        if numbers["fingers"] is not None:
            facts.min_contacts = numbers["fingers"]

    # ---------------------------------------------------------------------------- reward / success / obs
    def terms_source(self, facts) -> str:
        """Body lines of ``terms_<i>(env, action)`` after the shared prelude (``p``, ``tips``, ``tip_d``,
        ``palm_d``, ``cf``, ``n_touch``, ``act``); they ``return`` a dict of named [N] terms."""
        raise NotImplementedError

    def success_source(self, facts) -> str:
        """Body lines of ``success_<i>(env)`` after the prelude and ``bad``; they set ``ok`` (and may widen
        ``bad``)."""
        raise NotImplementedError

    def obs_source(self, facts) -> str:
        """Extra lines of ``obs_<i>(env)`` that add entries to ``out`` (default: none)."""
        return ""

    # ------------------------------------------------------------------------------------------ priors
    def prior(self, sim, rs, facts, init_q, cfg):
        """The tuned primitive prior (a :class:`~dexforge.control.primitives.Primitive`)."""
        raise NotImplementedError

    def generic_prior(self, sim, rs, facts, init_q, cfg):
        """The prior without per-task constants (default: the tuned one, when it has none)."""
        return self.prior(sim, rs, facts, init_q, cfg)

    def plan_segments(self, rs) -> list:
        """Motion-planning segments of a stage with this action (default: one plan to the stage goal)."""
        from dexforge.actions.goals import stage_goal
        from dexforge.control.segments import PlanSegment

        return [PlanSegment(lambda sim, w: stage_goal(sim, w, rs), [], "goal")]

    # ---------------------------------------------------------------------------------- decomposition
    def decompose(self, ctx: StepContext) -> dict[str, Any]:
        """``method``, ``control_joint``, ``success`` (and ``target``) of the stage for proposal step ``ctx``."""
        cfg = self.default_config()
        return {"method": cfg.method, "control_joint": self.control_mode(ctx),
                "success": f"{self.name} of the {ctx.word} completed"}

    def control_mode(self, ctx: StepContext) -> str:
        return self.default_config().control_mode


ACTIONS: Registry[Action] = Registry("action", ConfigError)
"""Every atomic action by name (filled by importing :mod:`dexforge.actions`)."""


def register(cls: type[Action]) -> type[Action]:
    """Class decorator: register one instance of an :class:`Action` subclass under ``cls.name``."""
    if not cls.name:
        raise ValueError(f"{cls.__name__} has no name")
    ACTIONS.register(cls.name, cls())
    return cls
