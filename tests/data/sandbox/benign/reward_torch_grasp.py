# kind: reward
import torch


def compute_dense_reward(env, action):
    # approach: fingertips to object; lift: object height over its start; smoothness: action magnitude
    d_tips = torch.linalg.norm(env.fingertip_pos - env.obj_pos[:, None, :], dim=-1)  # [N, 5]
    r_reach = 1.0 - torch.tanh(5.0 * d_tips.mean(dim=-1))
    lift = env.obj_pos[:, 2] - env.obj_init_pos[:, 2]
    r_lift = torch.clamp(lift / 0.1, 0.0, 1.0)
    r_goal = 1.0 - torch.tanh(4.0 * torch.linalg.norm(env.obj_pos - env.goal_pos, dim=-1))
    dot = (env.obj_quat * env.goal_quat).sum(-1).abs().clamp(1e-8, 1 - 1e-8)
    r_rot = -2.0 * torch.arccos(dot) / 3.1416
    r_act = -0.01 * (action ** 2).sum(dim=-1)
    if not hasattr(env, "_obj_init_z"):
        env._obj_init_z = env.obj_pos[:, 2].clone()
    terms = {"reach": r_reach, "lift": r_lift, "goal": r_goal, "rot": 0.1 * r_rot, "action": r_act}
    total = r_reach + 2.0 * r_lift + r_goal + 0.1 * r_rot + r_act
    return total, terms
