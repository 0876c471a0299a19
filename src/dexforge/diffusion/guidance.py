"""Guidance energies (product of experts → gradient guidance). Every term is a mean over the horizon.

Contract: a guidance function is ``guidance_energy(traj, ctx) -> [B]``, differentiable in torch, where
``traj = {"states": [B, H, S], "actions": [B, H, A]}`` in env units and ``ctx`` is a :class:`GuidanceContext`
as a dict (keys below). Terms follow DexHandDiff: pre-contact ``align + dyn``; post-contact
``succ + dyn + penalty``, blended per step by a smooth mask on the palm–contact distance; in-hand tasks
use ``goal + finger + dyn + penalty``.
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


def phase_mask(states: torch.Tensor, palm: tuple[int, int], contact: tuple[int, int], w: GuidanceWeights) -> torch.Tensor:
    """Smooth post-contact mask in [0, 1] per step: [B, H]."""
    d = (states[..., palm[0] : palm[1]] - states[..., contact[0] : contact[1]]).norm(dim=-1)  # [B, H]
    return torch.sigmoid((w.delta1 - d) / w.kappa)


def e_align(states, palm, contact, mask):
    d2 = ((states[..., palm[0] : palm[1]] - states[..., contact[0] : contact[1]]) ** 2).sum(-1)  # [B, H]
    return ((1 - mask) * d2).mean(-1) / 0.01  # scaled so 10 cm error ≈ 1


def e_succ(states, goal_idx: int, goal: float, mask=None, ramp: bool = True):
    err = (states[..., goal_idx] - goal) ** 2  # [B, H]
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
    """Two-phase contact-aware energy (manipulation after contact: door, hammer). Returns [B]."""
    s, a, w = traj["states"], traj["actions"], ctx["weights"]
    m = phase_mask(s, ctx["palm"], ctx["contact"], w)
    e = w.align * e_align(s, ctx["palm"], ctx["contact"], m)
    e = e + w.succ * e_succ(s, ctx["goal_idx"], ctx["goal"], mask=m)
    e = e + w.penalty * e_penalty(s, ctx["obj_idx"], w.delta2)
    if ctx.get("dynamics") is not None and a is not None:
        e = e + w.dyn * e_dyn(s, a, ctx["dynamics"], ctx["state_std"])
    return e


def inhand_guidance(traj: dict, ctx: dict) -> torch.Tensor:
    """In-hand energy (pen, block): goal + finger activity + dynamics + penalty. Returns [B]."""
    s, a, w = traj["states"], traj["actions"], ctx["weights"]
    e = w.succ * e_succ(s, ctx["goal_idx"], ctx["goal"])
    e = e + w.finger * e_finger(s, ctx["hand"], w.delta3)
    e = e + w.penalty * e_penalty(s, ctx["obj_idx"], w.delta2)
    if ctx.get("dynamics") is not None and a is not None:
        e = e + w.dyn * e_dyn(s, a, ctx["dynamics"], ctx["state_std"])
    return e


def naive_goal_guidance(traj: dict, ctx: dict) -> torch.Tensor:
    """Diffuser-style goal guidance: pull the object state to the goal at every step (no contact logic)."""
    return ctx["weights"].succ * e_succ(traj["states"], ctx["goal_idx"], ctx["goal"])
