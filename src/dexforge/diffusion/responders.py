"""Offline (heuristic) answers for the two DexHandDiff guidance prompts.

``guidance_template`` (stage 1) turns the environment description and the instruction into a
task-specific prompt; ``guidance_code`` (stage 2) writes ``guidance_energy`` from the task's goal
specification in ``req.context`` (``{"structure": "contact" | "inhand", "weights": {...}}``). Both go
through the same client → sandbox path as a real model."""

from __future__ import annotations

from dexforge.fm import FMRequest, register_responder

_CONTACT = '''import torch


def guidance_energy(traj, ctx):
    # traj [B, H, D] (actions then states, env units); returns [B]
    hand = traj[..., ctx["hand_idx"]]  # [B, H, 3] palm position
    if "contact_idx" in ctx:
        contact = traj[..., ctx["contact_idx"]]  # [B, H, 3] contact point moves with the object
    else:
        contact = ctx["contact_point"][:, None, :]
    obj = traj[..., ctx["object_idx"]]  # [B, H, K] goal quantities
    goal = ctx["goal"][:, None, :]
    h = traj.shape[1]
    dist = torch.sqrt(((hand - contact) ** 2).sum(-1) + 1e-9)  # [B, H]
    mask = torch.sigmoid((ctx["threshold"] - dist) / {kappa})  # smooth post-contact mask
    align = ((1 - mask) * dist ** 2).mean(-1) / 0.01
    ramp = torch.linspace(0.2, 1.0, h)
    succ = (ramp * mask * ((obj - goal) ** 2).sum(-1)).mean(-1)
    jump = (obj[:, 1:] - obj[:, :-1]).abs()
    penalty = (torch.relu(jump - {delta2}) ** 2).sum(-1).mean(-1) / {delta2} ** 2
    energy = {w_align} * align + {w_succ} * succ + {w_penalty} * penalty
    if "dynamics_energy" in ctx:
        energy = energy + {w_dyn} * ctx["dynamics_energy"](traj)
    return energy
'''

_INHAND = '''import torch


def guidance_energy(traj, ctx):
    # traj [B, H, D] (actions then states, env units); returns [B]
    obj = traj[..., ctx["object_idx"]]  # [B, H, K]
    goal = ctx["goal"][:, None, :]
    fingers = traj[..., ctx["hand_idx"]]
    h = traj.shape[1]
    ramp = torch.linspace(0.2, 1.0, h)
    succ = (ramp * ((obj - goal) ** 2).sum(-1)).mean(-1)
    motion = (fingers[:, 1:] - fingers[:, :-1]).abs().mean(-1)
    finger = (torch.relu({delta3} - motion) ** 2).mean(-1) / {delta3} ** 2
    jump = (obj[:, 1:] - obj[:, :-1]).abs()
    penalty = (torch.relu(jump - {delta2}) ** 2).sum(-1).mean(-1) / {delta2} ** 2
    energy = {w_succ} * succ + {w_finger} * finger + {w_penalty} * penalty
    if "dynamics_energy" in ctx:
        energy = energy + {w_dyn} * ctx["dynamics_energy"](traj)
    return energy
'''

DEFAULTS = {"kappa": 0.015, "delta2": 0.06, "delta3": 0.01, "w_align": 1.0, "w_succ": 1.0, "w_penalty": 1.0,
            "w_dyn": 0.1, "w_finger": 0.1}


@register_responder("guidance_template")
def answer_template(req: FMRequest) -> str:
    """Stage 1: a task-specific six-part prompt built from the template variables."""
    v = req.variables
    return (
        "1. Purpose: score planned trajectories for the task below; lower energy is better and its gradient "
        "steers diffusion sampling, so keep it smooth.\n"
        "2. Structure: dual phase blended by a sigmoid of the palm-to-contact distance: alignment (+ dynamics) "
        "before contact; goal + object-jump penalty (+ dynamics) after contact. In-hand tasks: goal, finger "
        "activity, penalty and dynamics in one phase.\n"
        f"3. Environment:\n{v.get('environment', '')}\n"
        "4. Prototype: def guidance_energy(traj, ctx) -> energy [B]; traj is a torch tensor [B, H, D].\n"
        f"5. Task: {v.get('task_instruction', '')}\n"
        f"6. Hints: {v.get('hints', 'none')}; normalise each term over H; no .detach()/.item()/.numpy()."
    )


@register_responder("guidance_code")
def answer_code(req: FMRequest) -> str:
    """Stage 2: guidance code from the goal specification (``req.context``)."""
    ctx = req.context or {}
    params = {**DEFAULTS, **(ctx.get("weights") or {})}
    template = _INHAND if ctx.get("structure") == "inhand" else _CONTACT
    code = template
    for k, val in params.items():
        code = code.replace("{" + k + "}", repr(float(val)))
    return f"```python\n{code}```"
