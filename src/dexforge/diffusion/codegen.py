"""Model-written guidance (DexHandDiff Sec. 5.2): template → task prompt → guidance code, validated and
trial-run in ``dexforge.sandbox`` with execution feedback, then wrapped for the planner."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from dexforge.diffusion.envs import LAYOUTS, TaskSpec

ENV_DESCRIPTIONS = {
    "door": "Adroit door: a 24-joint Shadow hand on a 4-DoF arm in front of a hinged door with a lever latch. "
            "The trajectory holds actions then states; states include the palm position, the door handle "
            "position (it moves with the door), the door hinge angle (rad, 0 = closed) and the latch angle.",
    "hammer": "Adroit hammer: the hand grasps a hammer by its handle and drives a nail into a board.",
    "pen": "Adroit pen: in-hand re-orientation of a pen to a target orientation.",
    "relocate": "Adroit relocate: pick a ball from the table and move it to a target position.",
    "block": "Shadow hand block: rotate a block about z to a target yaw in the palm.",
}


@dataclass
class GeneratedGuidance:
    """Code written by the model and the planner-ready callable."""

    code: str
    """The accepted source."""
    task_prompt: str
    """The stage-1 task-specific prompt."""
    fn: object
    """``fn(traj_dict, planner_ctx) -> [B]`` adapter around the generated ``guidance_energy``."""


def traj_layout(env: str, action_dim: int) -> dict:
    """Index sets of the [B, H, A+S] trajectory tensor handed to generated code."""
    L = LAYOUTS[env]
    off = action_dim
    lay = {"action_idx": list(range(action_dim)), "object_idx": [off + i for i in L.goal_idx],
           "state_idx": [off + i for i in L.obj]}
    if L.palm is not None:
        lay["hand_idx"] = list(range(off + L.palm[0], off + L.palm[1]))
        lay["contact_idx"] = list(range(off + L.contact[0], off + L.contact[1]))
    else:
        lay["hand_idx"] = list(range(off + L.hand[0], off + L.hand[1]))
    return lay


GOAL_ENTRIES = {
    "door": "door hinge angle (rad); ctx['goal'] [B, 1] is the target angle",
    "hammer": "nail depth (m); ctx['goal'] [B, 1] is the target depth",
    "pen": "pen axis unit vector x,y,z; ctx['goal'] [B, 3] is the desired axis",
    "relocate": "ball minus target position x,y,z (m); ctx['goal'] [B, 3] is zero",
    "block": "block orientation quaternion w,x,y,z; ctx['goal'] [B, 4] is the goal-yaw quaternion",
}
"""What the ``object_idx`` entries and ``ctx['goal']`` hold, per env (told to the model)."""


def describe_layout(lay: dict, env: str = "door") -> str:
    names = {"action_idx": "actions (normalized joint targets)", "hand_idx": "palm position x,y,z (m)",
             "contact_idx": "object contact point x,y,z (m)", "object_idx": "goal quantity: " + GOAL_ENTRIES[env],
             "state_idx": "other object state entries"}
    return "\n".join(f"- {k} = {v}: {names.get(k, k)}" for k, v in lay.items())


def generate_guidance(client, task: TaskSpec, action_dim: int, max_attempts: int = 3,
                      weights: dict | None = None) -> GeneratedGuidance:
    """Two-stage prompting through ``client``; the code is accepted only after the sandbox check."""
    from dexforge.fm import ask_code
    from dexforge.sandbox import accept_program, compile_program

    lay = traj_layout(task.env, action_dim)
    structure = "contact" if LAYOUTS[task.env].palm is not None else "inhand"
    spec = {"task": task.name, "structure": structure, "goal": task.goal, "weights": weights or {}}
    stage1 = client.ask("guidance_template", {"environment": ENV_DESCRIPTIONS[task.env] + "\n" + describe_layout(lay, task.env),
                                              "task_instruction": task.notes or task.name}, context=spec)
    code = ask_code(client, "guidance_code", {"task_prompt": stage1.text, "state_layout": describe_layout(lay, task.env),
                                              "ctx_keys": ", ".join(sorted(lay) + ["goal", "threshold", "horizon", "dynamics_energy"])},
                    validate=lambda c: accept_program(c, "guidance"), max_attempts=max_attempts, context=spec)
    energy = compile_program(code, "guidance")
    return GeneratedGuidance(code=code, task_prompt=stage1.text, fn=make_adapter(energy, lay))


def goal_entries(pctx: dict, k: int) -> torch.Tensor:
    """The planner goal as values of the ``k`` object_idx entries [1, k]: a scalar goal is repeated, a
    vector goal kept, a yaw goal (block) turned into its z-rotation quaternion (w, x, y, z)."""
    g = torch.as_tensor(pctx["goal"], dtype=torch.float32).reshape(-1)
    if pctx.get("goal_kind") == "yaw":
        half = g[0] / 2
        g = torch.stack([torch.cos(half), torch.zeros(()), torch.zeros(()), torch.sin(half)])
    if g.numel() == 1:
        g = g.expand(k)
    if g.numel() != k:
        raise ValueError(f"goal has {g.numel()} values for {k} goal entries")
    return g[None]


def make_adapter(energy, lay: dict):
    """Wrap a generated ``guidance_energy(traj [B,H,D], ctx)`` as a planner guidance ``fn(traj_dict, ctx)``."""

    def fn(traj: dict, pctx: dict) -> torch.Tensor:
        a, s = traj["actions"], traj["states"]
        x = torch.cat([a, s], -1)  # [B, H, A+S]
        B = x.shape[0]
        ad = a.shape[-1]
        ctx = dict(lay)
        ctx["goal"] = goal_entries(pctx, len(lay["object_idx"])).expand(B, -1).clone()  # [B, K]
        ctx["threshold"] = float(pctx["weights"].delta1)
        ctx["horizon"] = x.shape[1]
        dyn, std = pctx.get("dynamics"), pctx.get("state_std")
        if dyn is not None:
            def dynamics_energy(t):
                st, ac = t[..., ad:], t[..., :ad]
                return (((st[:, 1:] - dyn(st[:, :-1], ac[:, :-1])) / std) ** 2).mean(-1).mean(-1)

            ctx["dynamics_energy"] = dynamics_energy
        return energy(x, ctx)

    return fn
