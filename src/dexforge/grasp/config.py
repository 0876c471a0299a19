"""Tolerances and budgets of functional grasp synthesis (:class:`GraspConfig`)."""

from __future__ import annotations

from dataclasses import dataclass

from dexforge.grasp.metric import DEFAULT_MU, DEFAULT_NS

ALGORITHMS = ("LD_SLSQP", "LD_MMA", "LN_COBYLA")
"""nlopt algorithms the synthesizer accepts (measured against each other in ``bench/bench_grasp.py``)."""


@dataclass(frozen=True)
class GraspConfig:
    """Tolerances and budgets of the functional grasp optimization."""

    l_min: float = 1e-3
    """Minimum min-weight metric (l* <= 1/16 for 4 contacts x 4 cone edges)."""
    delta_dist: float = 0.006
    """Activation contact to p_act, m (the bar is 1 cm)."""
    delta_angle_deg: float = 20.0
    """Pad facing direction to d_act, degrees."""
    contact_tol: float = 1.5e-3
    """|pad distance| accepted as touching, m."""
    penetration_margin: float = 2e-3
    """Deepest accepted hand/object (and hand/hand) penetration, m."""
    mu: float = DEFAULT_MU
    """Friction coefficient of the metric's cones."""
    ns: int = DEFAULT_NS
    """Edges per friction cone."""
    algorithm: str = "LD_SLSQP"
    """nlopt algorithm (one of :data:`ALGORITHMS`)."""
    max_evals: int = 60
    """Objective evaluations per attempt."""
    ik_candidates: int = 12
    """(pre-shape, roll) candidates the IK sampler solves per attempt (the best one is kept)."""
    settle_iters: int = 25
    """Damped-least-squares iterations that project the IK sample onto the constraints before nlopt."""
    settle_reject: float = 0.005
    """Resample without running nlopt when the settled sample still violates a constraint by more (m)."""
    polish_evals: int = 10
    """Evaluations nlopt may spend raising l* after its first feasible point."""
    stall_evals: int = 15
    """Abandon an attempt whose merit (violation / contact_tol + l* shortfall / l_min) has not improved by
    3 % in this many evaluations before any feasible point."""
    max_attempts: int = 30
    """Attempts (resampled q0) per requested grasp before giving up on it."""
    max_p_act_offset: float = 0.01
    """Largest accepted distance (m) of ``p_act`` from the object surface (a grounding error beyond)."""
    table: bool = False
    """Keep the hand above the support plane z = 0 the object stands on (an obstacle, not a contact)."""
    pos_bound: float = 0.05
    """Hand translation box around the IK sample, m."""
    rot_bound: float = 0.6
    """Hand rotation-vector box around the IK sample, rad."""
    table_pos_bound: float = 0.08
    """``pos_bound`` when ``table`` is set (measured on the flashlight when it lay on its side: 3/10 -> 7/10
    feasible; without the table the wider box made the other objects slower, not better)."""
    table_rot_bound: float = 1.0
    """``rot_bound`` when ``table`` is set."""
    max_support_nz: float | None = None
    """Side-squeeze constraint: the outward surface normal's z component (object frame, z up) at the
    contact of every pad except the activation finger's is at most this (0 = at or below the height where
    the surface turns vertical, e.g. a lying tube's axis). Pads with a downward-facing inward normal
    press the object into its support when the fingers squeeze, and it squirts out on the lift (measured
    on the flashlight when it lay on its side). None: no constraint (the paper's formulation)."""
    max_side_height: float | None = None
    """Low-grasp constraint: the contact point of every pad except the activation finger's is at most this
    high (object frame z, m). An upright can whose button is on top, held by pads next to the button,
    pivots about them and slides out when tilted (measured on the air duster). None: no constraint."""


__all__ = ["ALGORITHMS", "GraspConfig"]
