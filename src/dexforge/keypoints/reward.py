"""IKER's keypoint reward as named terms with weights in config; each term is a batched function.

``r = sum_i w_i * term_i``; penalties return a positive magnitude and carry a negative weight. Every term
is logged under its name (``extras["terms"]``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class RewardConfig:
    """Weights and thresholds of the keypoint reward (IKER Sec. III-B)."""

    weights: dict[str, float] = field(default_factory=lambda: {
        "gripper_object_distance": -0.5, "direction": 2.0, "alignment": -2.0, "success_bonus": 5.0,
        "motion": -0.01, "drop": -10.0, "force": -0.02})
    """Term name -> weight (negative for penalties)."""
    success_distance: float = 0.05
    """Mean keypoint distance (m) under which a world counts as at the target (the paper's 5 cm)."""
    success_steps: int = 5
    """Consecutive steps under ``success_distance`` before the success bonus (and success) fire."""
    force_limit: float = 60.0
    """Contact force (N) between gripper and object above which the force penalty grows linearly."""
    drop_height: float = -0.05
    """Object centre height (m, table top = 0) under which it has fallen off the table."""


def gripper_object_distance(ee_pos: np.ndarray, obj_centre: np.ndarray) -> np.ndarray:
    """||EE - object centre|| (m). [N]"""
    return np.linalg.norm(ee_pos - obj_centre, axis=-1)


def direction(prev_centre: np.ndarray, centre: np.ndarray, target_centre: np.ndarray, dt: float) -> np.ndarray:
    """Object-centre velocity along the unit direction to the target centre (m/s), clipped to ±1. [N]"""
    to = target_centre - prev_centre
    u = to / np.maximum(np.linalg.norm(to, axis=-1, keepdims=True), 1e-6)
    return np.clip(np.sum((centre - prev_centre) * u, -1) / dt, -1.0, 1.0)


def alignment(kp: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Mean keypoint distance to the targets (m). kp, target [N, k, 3] -> [N]"""
    return np.linalg.norm(kp - target, axis=-1).mean(-1)


def motion(action: np.ndarray) -> np.ndarray:
    """Squared action norm. [N]"""
    return np.sum(action**2, -1)


def drop(obj_centre: np.ndarray, height: float) -> np.ndarray:
    """1 where the object fell below ``height``. [N]"""
    return (obj_centre[:, 2] < height).astype(float)


def force(contact: np.ndarray, limit: float) -> np.ndarray:
    """Excess of the total gripper-object contact force over ``limit`` (N). contact [N, G] -> [N]"""
    return np.maximum(contact.sum(-1) - limit, 0.0)


def combine(terms: dict[str, np.ndarray], weights: dict[str, float]) -> np.ndarray:
    """Weighted sum of the terms with non-zero weight. [N]"""
    total = np.zeros_like(next(iter(terms.values())), dtype=float)
    for k, v in terms.items():
        w = float(weights.get(k, 0.0))
        if w:
            total = total + w * v
    return total
