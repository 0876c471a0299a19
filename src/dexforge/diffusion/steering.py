"""Steering probe: does goal guidance change the *executed* actions, or only the planned states?

For fixed start states s_0 (taken from demonstrations) the planner plans towards several goals with the
same noise seeds. Reported per goal pair and per seed pair:

* ``action_rms_goal``: RMS difference of the first ``n_exec`` planned actions (the ones the receding-horizon
  loop executes) between two goals, same seed, in units of the per-dimension action std of the data;
* ``action_rms_seed``: the same between two seeds, same goal (the sampling noise the goal has to beat);
* ``planned_goal_delta``: difference of the planned goal quantity (door: hinge) ``n_exec`` steps ahead;
* ``rolled_goal_delta``: difference of the goal quantity that the learned dynamics predicts by rolling the
  executed actions forward from s_0 (what the actions are predicted to do, not what the plan claims).

No simulator rollouts: cheap enough to run before any retraining.

:func:`denoiser_gain` measures why guidance can be erased: how much of a change of the noisy input x_t the
joint net's x0 estimate passes on, per block and noise level (a denoiser that reproduces its input at low
noise has gain 1 there; gain 0 means x0 is predicted from s_0 alone and a guidance shift is undone at the
next denoising step).
"""

from __future__ import annotations

import numpy as np
import torch

from dexforge.diffusion.envs import goal_quantity


def probe_states(ds, lo: float, hi: float, n: int, seed: int = 0) -> np.ndarray:
    """``n`` demo states [n, S] whose goal quantity (door: hinge) lies in [lo, hi] (drawn without replacement)."""
    rng = np.random.default_rng(seed)
    cand = []
    for i, L in enumerate(ds.lengths):
        q = goal_quantity(ds.env, ds.states[i, : int(L)])[..., 0]  # [L]
        for t in np.nonzero((q >= lo) & (q <= hi))[0]:
            cand.append((i, int(t)))
    if not cand:
        raise ValueError(f"no demo state with goal quantity in [{lo}, {hi}]")
    pick = rng.choice(len(cand), size=min(n, len(cand)), replace=False)
    return np.stack([ds.states[cand[k][0], cand[k][1]] for k in pick])


@torch.no_grad()
def _rolled(planner, s0: np.ndarray, acts: np.ndarray) -> float:
    x = torch.as_tensor(s0, dtype=torch.float32)[None]  # [1, S]
    for a in acts:
        x = planner._dyn_env_units(x, torch.as_tensor(a, dtype=torch.float32)[None])
    return float(goal_quantity(planner.env, x[0].numpy())[0])


def steering_probe(planner, task_goal_pairs: list, states: np.ndarray, seeds=(0, 1), n_exec: int = 8) -> dict:
    """Plan from every state [M, S] for every (task, goal) in ``task_goal_pairs`` with every noise seed.

    Returns the metrics of the module docstring, averaged over states: ``action_rms_goal`` for the first
    and the last pair, ``action_rms_seed`` (first pair, first two seeds), ``first_action_by_goal`` (mean
    first executed action per goal, env units [K, A]), and per goal the mean planned / rolled goal quantity.
    """
    a_std = planner.anorm.std.numpy()  # [A]
    acts = {}  # (m, k, seed) -> [n_exec, A]
    planned, rolled = {}, {}
    for m, s0 in enumerate(states):
        for k, (task, goal) in enumerate(task_goal_pairs):
            for sd in seeds:
                a, st = planner.plan(s0, task, generator=torch.Generator().manual_seed(int(sd)), goal=goal)
                acts[m, k, sd] = a[:n_exec]
                if st is not None:
                    planned[m, k, sd] = float(goal_quantity(planner.env, st[n_exec])[0])
                rolled[m, k, sd] = _rolled(planner, s0, a[:n_exec])
    M, K = len(states), len(task_goal_pairs)

    def rms(x, y):
        return float(np.sqrt(np.mean(((x - y) / a_std) ** 2)))

    s0_, s1_ = seeds[0], seeds[1] if len(seeds) > 1 else seeds[0]
    out = {
        "states": M, "seeds": list(seeds), "n_exec": n_exec,
        "action_rms_goal": float(np.mean([rms(acts[m, 0, s0_], acts[m, K - 1, s0_]) for m in range(M)])),
        "action_rms_seed": float(np.mean([rms(acts[m, 0, s0_], acts[m, 0, s1_]) for m in range(M)])),
        "first_action_by_goal": [np.mean([acts[m, k, sd][0] for m in range(M) for sd in seeds], 0).tolist()
                                 for k in range(K)],
        "rolled_by_goal": [float(np.mean([rolled[m, k, sd] for m in range(M) for sd in seeds])) for k in range(K)],
        "start_mean": float(np.mean([goal_quantity(planner.env, s)[0] for s in states])),
    }
    if planned:
        out["planned_by_goal"] = [float(np.mean([planned[m, k, sd] for m in range(M) for sd in seeds]))
                                  for k in range(K)]
    out["rolled_goal_delta"] = out["rolled_by_goal"][-1] - out["rolled_by_goal"][0]
    if planned:
        out["planned_goal_delta"] = out["planned_by_goal"][-1] - out["planned_by_goal"][0]
    return out


@torch.no_grad()
def denoiser_gain(planner, states: np.ndarray, actions: np.ndarray, ts=(1, 5, 10, 25, 50, 90),
                  eps: float = 0.1, seed: int = 0) -> dict:
    """Input-to-output gain of the joint planner's denoiser on demo windows (states [M, H, S], actions
    [M, H, A], env units): for each training step t, noise the windows to x_t (s_0 inpainted), add
    ``eps`` × a unit-RMS random direction to the action block (then to the state block, s_0 excluded) and
    project the change of the net's x0 estimate on that direction: ``{t: {"actions": g, "states": g}}``."""
    if planner.kind != "joint":
        raise ValueError("denoiser_gain needs a joint (state-action) model")
    gen = torch.Generator().manual_seed(seed)
    sn = planner.snorm.norm(torch.as_tensor(states, dtype=torch.float32))  # [M, H, S]
    an = planner.anorm.norm(torch.as_tensor(actions, dtype=torch.float32))  # [M, H, A]
    x0 = torch.cat([an, sn], -1)  # [M, H, A+S]
    M, H, D = x0.shape
    ad = planner.ad
    from dexforge.diffusion.train import contact_features

    ext = contact_features(planner.contact_stats, torch.as_tensor(states[:, 0], dtype=torch.float32))  # [M, k]
    cond = torch.cat([sn[:, 0], ext], -1) if planner.joint_state_cond else None  # [M, S+k]
    if getattr(planner, "joint_goal_cond", False):  # goal part dropped (the unconditional branch)
        cond = torch.cat([cond, torch.zeros(M, planner.gd + 1)], -1)
    mask = {"actions": torch.zeros(1, H, D), "states": torch.zeros(1, H, D)}
    mask["actions"][..., :ad] = 1.0
    mask["states"][:, 1:, ad:] = 1.0
    acp = planner._scheduler_alphas()
    out: dict = {}
    for t in ts:
        ab = acp[int(t)]
        xt = ab.sqrt() * x0 + (1 - ab).sqrt() * torch.randn(x0.shape, generator=gen)
        xt[:, 0, ad:] = sn[:, 0]
        tt = torch.full((M,), int(t))
        base = planner.x0_estimate(planner.net(xt, tt, cond), xt, ab)
        row = {}
        for name, mk in mask.items():
            v = torch.randn(x0.shape, generator=gen) * mk
            v = v / v.pow(2).sum((1, 2), keepdim=True).div(mk.sum()).sqrt()  # unit RMS over the block
            d = planner.x0_estimate(planner.net(xt + eps * v, tt, cond), xt + eps * v, ab) - base
            row[name] = float(((d * v).sum((1, 2)) / (eps * (v * v).sum((1, 2)))).mean())
        out[int(t)] = row
    return out
