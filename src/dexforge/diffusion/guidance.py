"""Guidance energies (product of experts → gradient guidance). Every term is a mean over the horizon.

Contract: a guidance function is ``guidance_energy(traj, ctx) -> [B]``, differentiable in torch, where
``traj = {"states": [B, H, S], "actions": [B, H, A]}`` in env units and ``ctx`` is a :class:`GuidanceContext`
as a dict (keys below). Terms follow DexHandDiff: pre-contact ``align + dyn``; post-contact
``succ + dyn + penalty``, blended per step by a smooth mask on the palm–contact distance; in-hand tasks
use ``goal + finger + dyn + penalty``. Goals are a scalar on one state entry (door hinge, hammer nail
depth) or a vector (pen axis, relocate ball − target → 0) or a yaw (block), see :func:`goal_error`.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch


@dataclass
class GuidanceWeights:
    """Weights and thresholds of the hand-written guidance."""

    align: float = 1.0
    """Weight of the palm-to-contact alignment term."""
    succ: float = 1.0
    """Weight of the goal term."""
    dyn: float = 0.1
    """Weight of the dynamics-consistency term."""
    penalty: float = 1.0
    """Weight of the object-jump penalty."""
    finger: float = 0.1
    """Weight of the finger-activity term (in-hand tasks)."""
    delta1: float = 0.06
    """Palm–contact distance (m) below which the post-contact phase takes over (δ1)."""
    kappa: float = 0.015
    """Softness (m) of the phase mask's sigmoid."""
    delta2: float = 0.06
    """Max per-step object change before the penalty kicks in (δ2; rad for the door)."""
    delta3: float = 0.01
    """Min per-step finger motion rewarded by the finger term (δ3)."""


def _palm_delta(states: torch.Tensor, palm, contact, palm_rel=None) -> torch.Tensor:
    """Palm − contact vector per step [B, H, 3]: from two positions, or read directly (``palm_rel``)."""
    if palm_rel is not None:
        return states[..., palm_rel[0] : palm_rel[1]]
    return states[..., palm[0] : palm[1]] - states[..., contact[0] : contact[1]]


def phase_mask(states: torch.Tensor, palm: tuple[int, int] | None, contact: tuple[int, int] | None,
               w: GuidanceWeights, palm_rel: tuple[int, int] | None = None) -> torch.Tensor:
    """Smooth post-contact mask in [0, 1] per step: [B, H]."""
    d = _palm_delta(states, palm, contact, palm_rel).norm(dim=-1)  # [B, H]
    return torch.sigmoid((w.delta1 - d) / w.kappa)


def e_align(states, palm, contact, mask, palm_rel=None):
    d2 = (_palm_delta(states, palm, contact, palm_rel) ** 2).sum(-1)  # [B, H]
    return ((1 - mask) * d2).mean(-1) / 0.01  # scaled so 10 cm error ≈ 1


def goal_error(states: torch.Tensor, goal_idx, goal, kind: str = "vector") -> torch.Tensor:
    """Squared goal error per step [B, H]. ``goal_idx``: an int (scalar goal, the door's hinge) or a list of
    indices; ``goal``: a float, [K] or [B, K]. ``kind="yaw"``: ``goal_idx`` holds a quaternion (w, x, y, z)
    and the error is 2·(1 − cos(yaw − goal)) (wrap-safe, ≈ Δyaw² near the goal)."""
    if isinstance(goal_idx, int):
        return (states[..., goal_idx] - goal) ** 2
    q = states[..., list(goal_idx)]  # [B, H, K]
    g = torch.as_tensor(goal, dtype=states.dtype, device=states.device)
    if g.dim() == 2:  # [B, K] -> [B, 1, K]
        g = g[:, None, :]
    if kind == "yaw":
        w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
        yaw = torch.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))  # [B, H]
        gy = g[..., 0] if g.dim() else g  # [], [1]->[] or [B, 1, 1]->[B, 1]
        return 2 * (1 - torch.cos(yaw - gy))
    return ((q - g) ** 2).sum(-1)


def e_succ(states, goal_idx, goal, mask=None, ramp: bool = True, kind: str = "vector"):
    err = goal_error(states, goal_idx, goal, kind)  # [B, H]
    H = err.shape[-1]
    wt = torch.linspace(0.2, 1.0, H, device=err.device) if ramp else torch.ones(H, device=err.device)
    if mask is not None:
        wt = wt * mask
    return (wt * err).mean(-1)


def e_penalty(states, obj_idx: list[int], delta2: float):
    d = (states[:, 1:, obj_idx] - states[:, :-1, obj_idx]).abs()  # [B, H-1, K]
    return (torch.relu(d - delta2) ** 2).sum(-1).mean(-1) / delta2**2


def e_dyn(states, actions, dynamics, state_std):
    pred = dynamics(states[:, :-1], actions[:, :-1])  # [B, H-1, S]
    return (((states[:, 1:] - pred) / state_std) ** 2).mean(-1).mean(-1)


def e_finger(states, finger: tuple[int, int], delta3: float):
    d = (states[:, 1:, finger[0] : finger[1]] - states[:, :-1, finger[0] : finger[1]]).abs().mean(-1)  # [B, H-1]
    return (torch.relu(delta3 - d) ** 2).mean(-1) / delta3**2


def contact_guidance(traj: dict, ctx: dict) -> torch.Tensor:
    """Two-phase contact-aware energy (manipulation after contact: door, hammer, relocate). Returns [B]."""
    s, a, w = traj["states"], traj["actions"], ctx["weights"]
    rel, kind = ctx.get("palm_rel"), ctx.get("goal_kind", "vector")
    m = phase_mask(s, ctx["palm"], ctx["contact"], w, rel)
    e = w.align * e_align(s, ctx["palm"], ctx["contact"], m, rel)
    e = e + w.succ * e_succ(s, ctx["goal_idx"], ctx["goal"], mask=m, kind=kind)
    e = e + w.penalty * e_penalty(s, ctx["obj_idx"], w.delta2)
    if ctx.get("dynamics") is not None and a is not None:
        e = e + w.dyn * e_dyn(s, a, ctx["dynamics"], ctx["state_std"])
    return e


def inhand_guidance(traj: dict, ctx: dict) -> torch.Tensor:
    """In-hand energy (pen, block): goal + finger activity + dynamics + penalty. Returns [B]."""
    s, a, w = traj["states"], traj["actions"], ctx["weights"]
    e = w.succ * e_succ(s, ctx["goal_idx"], ctx["goal"], kind=ctx.get("goal_kind", "vector"))
    e = e + w.finger * e_finger(s, ctx["hand"], w.delta3)
    e = e + w.penalty * e_penalty(s, ctx["obj_idx"], w.delta2)
    if ctx.get("dynamics") is not None and a is not None:
        e = e + w.dyn * e_dyn(s, a, ctx["dynamics"], ctx["state_std"])
    return e


def naive_goal_guidance(traj: dict, ctx: dict) -> torch.Tensor:
    """Diffuser-style goal guidance: pull the object state to the goal at every step (no contact logic)."""
    return ctx["weights"].succ * e_succ(traj["states"], ctx["goal_idx"], ctx["goal"],
                                        kind=ctx.get("goal_kind", "vector"))


def rollout_energy(base, k: int):
    """Wrap ``base(traj, ctx)`` so it scores the states of a learned-dynamics rollout of the first ``k``
    planned actions from s_0 ([B, k+1, S]); the energy's gradient then reaches the actions through T(s, a)
    for every term, not only through the dynamics-consistency term."""

    def energy(traj: dict, ctx: dict) -> torch.Tensor:
        s, a = traj["states"], traj["actions"]
        x = s[:, 0]
        xs = [x]
        for t in range(min(int(k), a.shape[1] - 1)):
            x = ctx["dynamics"](x, a[:, t])
            xs.append(x)
        return base({"states": torch.stack(xs, 1), "actions": None}, ctx)

    return energy

