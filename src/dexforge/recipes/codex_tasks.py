"""The six CoDex tasks: a functional tool, a target object, their placement, and instruction matching.

A task scene puts ``franka_leap`` at the table (base at x = -0.5), the tool in front of it and the target
(``dexforge.assets.objects.codex_targets``) beside it, plus four grounding cameras around the tool. The goal
location is the target's ``target`` site pushed ``standoff`` metres out along its normal: the tool's effect
point should land there with its functional axis aimed at the site.

:func:`match_task` maps an instruction to one task: the ``functional_object`` prompt names the tool, then the
target is the task's target whose words occur in the instruction; an instruction that names no supported
tool or target is refused (``ConfigError``) rather than turned into another task.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from dexforge.errors import ConfigError

TOOL_NAME = "tool"
"""Scene name of the functional object."""
TARGET_NAME = "target"
"""Scene name of the target object."""
GROUNDING_VIEWS = ("tool_front", "tool_front_left", "tool_front_right", "tool_left", "tool_back", "tool_right",
                   "tool_top")
"""Cameras (looking at the tool) that semantic grounding points in."""


@dataclass(frozen=True)
class CodexTask:
    """One CoDex task."""

    name: str
    instruction: str
    """Canonical instruction (held-out phrasings live in the tests and the bench)."""
    tool: str
    """Registry id of the functional object."""
    target: str
    """Registry id of the target object (``codex/*``)."""
    target_words: tuple[str, ...]
    """Words that name the target in an instruction."""
    tool_pos: tuple[float, float] = (0.0, 0.12)
    """Tool position on the table (x, y), m."""
    tool_yaw: float = 0.0
    """Tool yaw on the table (deg)."""
    target_pos: tuple[float, float] = (0.25, -0.22)
    target_yaw: float = 0.0
    standoff: float = 0.12
    """Distance (m) from the target site, along its normal, at which the effect point should be."""
    primitive: tuple[tuple[str, float | str], ...] = ()
    """``GMAConfig`` fields this task's primitive overrides (``codex.gma_config``), as (name, value) pairs."""
    pool: int | None = None
    """Grasps synthesized per kept candidate (``CodexConfig.pool`` when None)."""
    goal_weights: tuple[tuple[str, float], ...] = ()
    """``goals.scoring.ScoreWeights`` fields this task's offline goal scorer overrides."""
    grasp: tuple[tuple[str, float], ...] = ()
    """``grasp.GraspConfig`` fields this task's synthesis overrides (e.g. ``max_side_height``)."""

    @property
    def slug(self) -> str:
        return self.name


TASKS: dict[str, CodexTask] = {t.name: t for t in (
    CodexTask("illuminate_toy", "illuminate the toy sloth with the flashlight", "functional/flashlight",
              "codex/toy_sloth", ("toy", "sloth", "plush", "doll", "teddy"), target_pos=(0.32, -0.15),
              standoff=0.15, pool=16,
              primitive=(("press_iterations", 5), ("press_point", "pad"), ("press_depth", 0.05),
                         ("press_standoff", 0.01), ("actuate_steps", 30)),
              goal_weights=(("tilt_scale", 100.0), ("clearance_scale", 0.03))),
    CodexTask("spray_whiteboard", "spray the whiteboard", "functional/spray_bottle", "codex/whiteboard",
              ("whiteboard", "board"), target_pos=(0.35, -0.16), standoff=0.14),
    CodexTask("spray_plant", "spray the plant", "functional/spray_bottle", "codex/potted_plant",
              ("plant", "flower", "leaves", "leaf", "fern"), target_pos=(0.33, -0.15), standoff=0.12),
    CodexTask("clean_keyboard", "clean the keyboard with the air duster", "functional/air_duster",
              "codex/keyboard", ("keyboard", "keys"), target_pos=(0.22, -0.25), standoff=0.1,
              pool=8, goal_weights=(("rotation_scale", 1.0), ("clearance_scale", 0.03)),
              grasp=(("max_side_height", 0.15),), primitive=(("press_iterations", 5),)),
    CodexTask("glue_blocks", "glue the wood blocks together", "functional/hot_glue_gun", "codex/wood_blocks",
              ("block", "blocks", "wood", "wooden", "cubes"), target_pos=(0.22, -0.22), standoff=0.06),
    CodexTask("grind_salt", "add salt to the beans", "functional/salt_grinder", "codex/bean_plate",
              ("bean", "beans", "plate", "food", "dish", "meal"), target_pos=(0.22, -0.22), standoff=0.12),
)}


HELD_OUT: dict[str, str] = {
    "mist the ferns on the windowsill plant": "spray_plant",
    "light up the plush sloth": "illuminate_toy",
    "blow the crumbs out of the keyboard": "clean_keyboard",
    "stick the two wooden blocks together": "glue_blocks",
    "season my beans": "grind_salt",
    "spritz some water on the whiteboard": "spray_whiteboard",
}
"""Held-out phrasings (never the canonical instruction) -> task name: what the bench and tests run."""


def _cam(name: str, centre, az_deg: float, elev_deg: float, dist: float) -> dict:
    az, el = math.radians(az_deg), math.radians(elev_deg)
    pos = [centre[0] + dist * math.cos(el) * math.cos(az), centre[1] + dist * math.cos(el) * math.sin(az),
           centre[2] + dist * math.sin(el)]
    return {"name": name, "pos": [round(p, 4) for p in pos], "lookat": [round(c, 4) for c in centre], "fovy": 45.0}


def scene_dict(task: CodexTask, *, tool_pos: tuple[float, float] | None = None, tool_yaw: float | None = None,
               episode_steps: int = 400) -> dict:
    """Scene config dict of ``task`` (optionally with the tool moved, for randomized trials)."""
    x, y = tool_pos if tool_pos is not None else task.tool_pos
    yaw = math.radians(task.tool_yaw if tool_yaw is None else tool_yaw)
    tyaw = math.radians(task.target_yaw)
    c = (x, y, 0.09)
    cams = [_cam("tool_front", c, 0, 8, 0.42), _cam("tool_front_left", c, 45, 15, 0.42),
            _cam("tool_front_right", c, -45, 15, 0.42), _cam("tool_left", c, 90, 35, 0.42), _cam("tool_back", c, 180, 35,
            0.42), _cam("tool_right", c, -90, 35, 0.42), _cam("tool_top", (x + 0.001, y, 0.0), 0, 89, 0.6)]
    scene_cam = {"name": "task_view", "pos": [0.75, 0.55, 0.55], "lookat": [0.1, -0.05, 0.1], "fovy": 50.0}
    return {
        "name": f"codex_{task.name}",
        "instruction": task.instruction,
        "robot": {"name": "franka_leap", "base_pos": [-0.5, 0.0, 0.0]},
        "objects": [
            {"name": TOOL_NAME, "asset": task.tool, "pos": [x, y, 0.0],
             "quat": [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]},
            {"name": TARGET_NAME, "asset": task.target, "pos": [task.target_pos[0], task.target_pos[1], 0.0],
             "quat": [math.cos(tyaw / 2), 0.0, 0.0, math.sin(tyaw / 2)], "fixed": True},
        ],
        "cameras": ["left_overhead", "right_overhead", "top_down", scene_cam, *cams],
        "sim": {"episode_steps": episode_steps},
    }


def match_task(client, instruction: str) -> CodexTask:
    """The task an instruction asks for (tool by the ``functional_object`` prompt, target by its words)."""
    from dexforge.assets.objects import OBJECTS
    from dexforge.goals.grounding import choose_tool

    tools = {t.tool: OBJECTS.get(t.tool).info.as_prompt_dict() for t in TASKS.values()}
    tool = choose_tool(client, instruction, tools)
    supported = "; ".join(f"'{t.instruction}'" for t in TASKS.values())
    if tool is None:
        raise ConfigError(f"no library tool fits '{instruction}'; supported CoDex tasks: {supported}", "task")
    words = set(instruction.lower().replace(",", " ").split())
    cands = [t for t in TASKS.values() if t.tool == tool]
    named = [t for t in cands if words & set(t.target_words)]
    if len(named) == 1:
        return named[0]
    if not named and len(cands) == 1 and not _names_other_target(words, cands[0]):
        return cands[0]
    raise ConfigError(f"'{instruction}': the tool is the {tool}, but the instruction names "
                      f"{'no' if not named else 'more than one'} supported target for it "
                      f"({', '.join(t.target for t in cands)}); supported CoDex tasks: {supported}", "task")


def _names_other_target(words: set[str], task: CodexTask) -> bool:
    return any(words & set(t.target_words) for t in TASKS.values() if t.name != task.name)


__all__ = ["GROUNDING_VIEWS", "HELD_OUT", "TARGET_NAME", "TASKS", "TOOL_NAME", "CodexTask", "match_task", "scene_dict"]
