"""Settings, per-world inputs and outcomes of CoDex's grasp-move-actuate primitive
(:mod:`dexforge.recipes.codex_primitive`), and the 38-D action layout of its policy."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FINGER_GROUP = {"thumb": 0, "index": 1, "middle": 2, "ring": 3}
"""Activation finger -> contact group index (th, ff, mf, rf, lf, palm) and observation code."""
FINGER_JOINTS = {"thumb": ("th_mcp", "th_ipl"), "index": ("if_mcp", "if_pip", "if_dip"),
                 "middle": ("mf_mcp", "mf_pip", "mf_dip"), "ring": ("rf_mcp", "rf_pip", "rf_dip")}
"""Flexion joints of each finger (closing = increasing)."""
ACTION_DIM = 38
OBS_DIM = 23
IX_GRASP = slice(0, 16)
IX_PRE = slice(16, 32)
IX_POSE = slice(32, 38)


@dataclass(frozen=True)
class GMAConfig:
    """Grasp-move-actuate primitive settings (durations in control steps at 20 Hz)."""

    prepre_backoff: float = 0.10
    """Pre-pre-contact distance behind the grasp along the palm normal (m)."""
    pregrasp_backoff: float = 0.04
    """Pre-grasp distance behind the grasp (m)."""
    pregrasp_fraction: float = 0.4
    """Pre-grasp joints as a fraction of the grasp joints at zero action."""
    approach_steps: int = 15
    grasp_steps: int = 15
    close_steps: int = 15
    squeeze: float = 0.25
    """Extra closing (rad) of the non-activation fingers' flexion joints: grip force of position control."""
    lift_height: float = 0.15
    lift_steps: int = 25
    move_steps: int = 60
    move_waypoints: int = 0
    """With > 0 the move follows the palm's straight line and slerp from the lifted pose to the goal
    through this many IK waypoints, each solved from the previous solution (the arm joints are interpolated
    between consecutive waypoints); 0: one joint-space chord to the goal's IK solution. The chord swung the
    air duster's can into the table on the way to its 41-degree goal (measured: tool base 1.1 cm above the
    table mid-move, then pushed out of the hand)."""
    actuate_steps: int = 20
    actuate_squeeze: float = 0.0
    """Extra closing (rad) of the non-activation fingers' flexion joints while actuating, on top of
    ``squeeze``: holds the tool against the press (a tighter grip from the start pushed the air duster
    out of the hand while closing)."""
    actuate_close: float = 0.6
    """Extra closing (rad) of the activation finger's flexion joints to actuate (without ``d_act_obj``)."""
    press_depth: float = 0.035
    """With ``d_act_obj``: the activation fingertip's targets move this far (m) along the actuation direction
    (damped least squares on the finger's 4 joints, from the fingertip Jacobian). Measured on the screened
    candidates (15 worlds each): 0.025 m left the salt grinder's twist at 0.81-0.85 of its threshold (0/5),
    0.035 m: 4/5 actuated, glue gun 3/5 either way; 0.045 m: glue gun 2/5."""
    press_iterations: int = 1
    """Damped least-squares iterations of the press target (1: one linear step from the current finger
    pose). One step mispredicts a long reach: on the air duster the finger reached its targets with the
    fingertip at the button's surface, 3.5 cm short of the commanded depth (activation 0.77 of threshold)."""
    press_point: str = "tip"
    """What the press moves onto the activation point: ``"tip"``, the fingertip site (the end of the distal
    link, ~16 mm from where the pad touches), or ``"pad"``, the distal pad's centre, aimed one pad radius
    outside the activation point along -d_act (so the pad's contact point lands on it). Measured on the
    standing flashlight's 18 mm side button: with the tip the thumb pad slid off the button's rim onto the
    tube (activation 0-0.15 of threshold)."""
    press_standoff: float = 0.0
    """With > 0 (and ``d_act_obj``) the actuation is staged: the first half of ``actuate_steps`` only reaches
    (the press point to this far outside the activation point along -d_act), the second half presses. 0: one
    combined reach-and-press target, which on the flashlight dragged the index pad into the tube beside the
    button (activation 0; staged with 1 cm: 1.6)."""
    max_lead: float = 0.08
    """rad: arm targets stay within this of the measured joints (anti-windup of the palm tracking)."""
    grasp_residual: float = 0.5
    """rad per unit action on the grasp joints (paper: 0.5)."""
    pose_residual_pos: float = 0.02
    """m per unit action of the residual hand position."""
    pose_residual_rot: float = 0.15
    """rad per unit action of the residual hand rotation."""
    stable_dist: float = 0.04
    """Tool drift in the palm frame (m) up to which the grasp counts as stable (paper Table 2: 0.04)."""
    lift_min: float = 0.1
    """Height gain (m) of the tool that counts as lifted (paper: 0.1)."""
    moved_dist: float = 0.04
    """Effect point to goal effect location (m) that counts as moved to the task pose."""
    moved_angle_deg: float = 25.0
    """Functional-axis angle to the goal axis (deg) that counts as moved."""

    @property
    def total_steps(self) -> int:
        return (self.approach_steps + self.grasp_steps + self.close_steps + self.lift_steps + self.move_steps
                + self.actuate_steps)


@dataclass
class Episode:
    """Per-world inputs of one batch of primitive executions (tool frame = the tool at rest, origin)."""

    hand_pos: np.ndarray  # [N, 3] grasp palm position, tool frame
    hand_quat: np.ndarray  # [N, 4] grasp palm orientation, tool frame
    joints: np.ndarray  # [N, 16] candidate grasp joints (HAND_JOINTS order)
    finger: np.ndarray  # [N] int activation finger (FINGER_GROUP)
    goal_pos: np.ndarray  # [N, 3] tool goal position (world)
    goal_quat: np.ndarray  # [N, 4]
    p_eff_obj: np.ndarray  # [3] effect point, tool frame
    axis_obj: np.ndarray  # [3] functional axis, tool frame
    d_act_obj: np.ndarray | None = None  # [3] actuation direction, tool frame (None: close the finger instead)
    p_act_obj: np.ndarray | None = None  # [3] activation point, tool frame (with d_act_obj: reach it, then press)


@dataclass
class Outcome:
    """Per-world results of one execution."""

    stable: np.ndarray  # [N] bool: grasp held through lifting
    lifted: np.ndarray  # [N] bool
    moved: np.ndarray  # [N] bool
    actuated: np.ndarray  # [N] bool
    holistic: np.ndarray  # [N] bool
    drift: np.ndarray  # [N] tool drift in the palm frame at the end (m)
    eff_dist: np.ndarray  # [N] effect point to goal location (m)
    axis_cos: np.ndarray  # [N] functional axis vs goal axis
    upright_cos: np.ndarray  # [N] tool up vs goal up
    act_level: np.ndarray  # [N] max activation level (1 = threshold)
    finger_force: np.ndarray  # [N] max activation-finger contact force while actuating (N)
    collision: np.ndarray  # [N] bool: the hand touched the target object or the tool hit it
    frames: list[np.ndarray]

    def rates(self) -> dict:
        return {k: float(getattr(self, k).mean()) for k in ("stable", "moved", "actuated", "holistic")}
