# kind: guidance
import torch


def guidance_energy(traj, ctx):
    hand = traj[:, :, ctx["hand_idx"]]        # [B, H, 3]
    obj = traj[:, :, ctx["object_idx"]]       # [B, H, 3]
    contact = ctx["contact_point"][:, None, :]
    goal = ctx["goal"][:, None, :]
    d_contact = torch.linalg.norm(hand - contact, dim=-1)            # [B, H]
    post = torch.sigmoid((ctx["threshold"] - d_contact) / 0.01)       # smooth phase mask
    e_align = ((1 - post) * d_contact).mean(dim=1)
    e_goal = (post * torch.linalg.norm(obj - goal, dim=-1)).mean(dim=1)
    jumps = torch.linalg.norm(obj[:, 1:] - obj[:, :-1], dim=-1)
    e_pen = torch.relu(jumps - 0.05).mean(dim=1)
    return e_align + e_goal + e_pen
