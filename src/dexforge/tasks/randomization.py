"""Default domain randomization of generated tasks.

Without it every world of a generated task is the same world, and a success rate measured over N worlds is
0 or 1. The default is small on purpose: the task stays the task the critic checked (objects stay on the
table, reachable, apart), but a policy or prior must handle a spread of start states.

* Free objects (the apple, the bottle, and also destinations such as the bowl): xy position
  +-:data:`OBJECT_POS` m and yaw +-:data:`OBJECT_YAW` rad. :class:`~dexforge.scene.config.RandomizationConfig`
  applies one half-width to every free object, so a free destination moves too; that is kept deliberately:
  carry goals and the place/release checks read the destination's pose per world
  (:func:`dexforge.recipes.priors.stage_goal`), and a fixed bowl would hide a world-0 assumption.
* Articulated objects (the cabinet) are fixed bodies: only the robot's start posture is perturbed.
* The robot: every joint +-:data:`ROBOT_QPOS` rad around its initial value.
"""

from __future__ import annotations

from dexforge.scene.config import RandomizationConfig

OBJECT_POS = 0.015
"""Half-width (m) of the uniform xy noise on free objects' positions."""
OBJECT_YAW = 0.15
"""Half-width (rad) of the uniform yaw noise on free objects."""
ROBOT_QPOS = 0.015
"""Half-width (rad) of the uniform noise on the robot's initial joint values."""


def default_randomization() -> RandomizationConfig:
    """The randomization ``dexforge generate`` writes into a task whose configured scene has none."""
    return RandomizationConfig(object_pos=OBJECT_POS, object_yaw=OBJECT_YAW, robot_qpos=ROBOT_QPOS)


def apply_default(cfg, randomization: RandomizationConfig | None):
    """``cfg`` (SceneConfig) with ``randomization`` when its own is all off (a configured non-zero one is
    kept); ``randomization=None`` leaves ``cfg`` as it is."""
    if randomization is None or cfg.randomization != RandomizationConfig():
        return cfg
    return cfg.model_copy(update={"randomization": randomization})
