"""Task proposals: the schema a model answers in, and the verification against the library."""

from __future__ import annotations

import re
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator

ATOMIC_ACTIONS = ("approach", "grasp", "release", "move", "lift", "open", "close", "push", "pull", "rotate",
                  "press")
"""Atomic step verbs (GenDexHand: compound actions such as 'pick up' split into approach + grasp)."""

ControlMode = Literal["hand", "arm", "both"]


MAX_STEPS = 10
"""Most atomic steps a proposal may have: storing an object in a drawer takes eight (approach, grasp and pull
the handle, let go, approach, grasp, carry, release the object); the old limit of five rejected it."""


class _M(BaseModel):
    model_config = ConfigDict(extra="ignore")


class ProposalObject(_M):
    """An object the task uses."""

    name: str
    """Scene name (letters, digits, underscore), used by steps, directives and stages."""
    asset: str
    """Library id, e.g. ``everyday/apple``."""
    role: str = "manipulated"
    """manipulated | container | support | articulated | context."""
    note: str = ""
    """Why this object fits the task (its relevant properties)."""

    @field_validator("name")
    @classmethod
    def _name(cls, v: str) -> str:
        if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", v):
            raise ValueError(f"object name '{v}' must be letters, digits and underscores")
        return v


class ProposalStep(_M):
    """One atomic action."""

    action: Literal["approach", "grasp", "release", "move", "lift", "open", "close", "push", "pull", "rotate",
                    "press"]
    """Atomic verb (:data:`ATOMIC_ACTIONS`)."""
    object: str
    """Name of the object acted on (a :class:`ProposalObject` name)."""
    target: str | None = None
    """Destination object name for move (e.g. the bowl) or None."""
    control_mode: ControlMode
    """hand (fine finger work), arm (gross motion) or both (coordinated)."""
    text: str = ""
    """The step as a short imperative sentence."""
    reason: str = ""
    """Why this control mode."""


class SceneContext(_M):
    environment: str = "kitchen"
    complexity: Literal["Basic", "Intermediate", "Advanced"] = "Basic"
    duration: Literal["Short", "Medium", "Long"] = "Short"
    category: str = "Pick-and-Place"


class Proposal(_M):
    """A task proposal (GenDexHand's proposal prompt output, as JSON)."""

    task_name: str
    """snake_case identifier; also the task directory name."""
    description: str
    """One or two plain sentences of what the robot must accomplish."""
    objects: list[ProposalObject] = Field(min_length=1)
    steps: list[ProposalStep] = Field(min_length=1, max_length=MAX_STEPS)
    scene_context: SceneContext = Field(default_factory=SceneContext)
    spatial_considerations: list[str] = Field(default_factory=list)
    success_criteria: list[str] = Field(min_length=1)
    instruction: str | None = None
    """The human instruction this proposal expands (instruction-guided proposals only)."""
    interpreted_goal: str = ""
    substitutions: list[str] = Field(default_factory=list)
    """Notes such as 'pear is not in the library; using everyday/apple (same category: fruit)'."""
    template: str = ""
    """Which task family the offline generator used (empty for real models)."""

    @field_validator("task_name")
    @classmethod
    def _task_name(cls, v: str) -> str:
        v = re.sub(r"[^A-Za-z0-9_]+", "_", v.strip()).strip("_").lower()
        if not v:
            raise ValueError("task_name must contain letters or digits")
        return v[:60]

    def object_names(self) -> list[str]:
        return [o.name for o in self.objects]

    def asset_of(self, name: str) -> str:
        for o in self.objects:
            if o.name == name:
                return o.asset
        raise KeyError(name)

    def joint_requirements(self) -> dict[str, str]:
        """Articulated object name -> 'closed' | 'open': the initial state its first open/close step needs."""
        req: dict[str, str] = {}
        for s in self.steps:
            if s.action in ("open", "pull") and s.object not in req:
                req[s.object] = "closed"
            elif s.action in ("close", "push") and s.object not in req:
                req[s.object] = "open"
        return req


def verify_proposal(p: Proposal, available: set[str]) -> list[str]:
    """Problems that make a proposal unusable (empty = fine). Missing assets are named explicitly."""
    problems: list[str] = []
    missing = sorted({o.asset for o in p.objects if o.asset not in available})
    if missing:
        problems.append(
            "these objects are not in the library: " + ", ".join(missing)
            + " — choose only ids from the available objects list"
        )
    names = p.object_names()
    if len(set(names)) != len(names):
        problems.append("object names must be unique")
    for i, s in enumerate(p.steps):
        if s.object not in names:
            problems.append(f"steps[{i}].object '{s.object}' is not one of the selected objects ({', '.join(names)})")
        if s.target is not None and s.target not in names:
            problems.append(f"steps[{i}].target '{s.target}' is not one of the selected objects ({', '.join(names)})")
    return problems
