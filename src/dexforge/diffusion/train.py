"""Training: dynamics T(s,a), inverse dynamics, and the three diffusion models (joint state-action for
DexHandDiff, state-only for Diffuser / Decision Diffuser, action-only for Diffusion Policy)."""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch

from dexforge.diffusion.data import TrajectoryDataset
from dexforge.diffusion.envs import goal_difference, goal_quantity
from dexforge.diffusion.model import DynamicsModel, InverseDynamics, TemporalUnet


@dataclass
class TrainConfig:
    """Training budget and model sizes."""

    horizon: int = 16
    """Planning horizon H (the paper: door 32, others 16; 16 here with replanning every 8 steps)."""
    dim: int = 32
    """U-Net base channel width."""
    mults: tuple[int, ...] = (1, 2)
    """U-Net channel multipliers per resolution."""
    diffusion_steps: int = 100
    """Number of training diffusion steps N."""
    prediction: str = "sample"
    """What the denoiser predicts: ``sample`` (x0, as Diffuser's default), ``epsilon`` (DDPM noise) or ``v``
    (v = √ᾱ ε − √(1−ᾱ) x0, so x0 = √ᾱ x_t − √(1−ᾱ) v: the estimate passes x_t on at low noise)."""
    steps: int = 6000
    """Gradient steps per diffusion model (upper bound; see ``max_seconds``)."""
    max_seconds: float = 0.0
    """Wall-clock cap for all diffusion models together, split evenly (0: no cap; steps only)."""
    dyn_steps: int = 1500
    """Gradient steps for the dynamics and inverse-dynamics models."""
    batch: int = 64
    """Batch size."""
    lr: float = 1e-3
    """AdamW peak learning rate (diffusion models), after a linear warmup."""
    warmup: int = 200
    """Linear learning-rate warmup steps."""
    lr_final: float = 0.05
    """Learning rate at the last step as a fraction of ``lr``: after the warmup it follows a cosine from 1 to
    ``lr_final`` over ``steps`` (1: constant, the earlier sessions' schedule). A wall-clock cap
    (``max_seconds``) that stops training early leaves the cosine unfinished."""
    weight_decay: float = 1e-4
    """AdamW weight decay."""
    ema: float = 0.995
    """EMA decay of the diffusion weights that are saved and sampled (0: no EMA)."""
    action_weight: float = 1.0
    """Loss weight of the action entries of the joint model (the executed part of the plan; states weigh 1)."""
    dyn_loss_weight: float = 0.1
    """Weight of the dynamics-consistency loss on the joint model's x0 prediction."""
    joint_state_cond: bool = True
    """Joint model: condition the denoiser on s_0 (added to the step embedding) besides inpainting it.
    False: s_0 reaches the net only through the inpainted first state of x_t (Diffuser / DexHandDiff)."""
    cond_contact: bool = True
    """Every net also gets the contact point's placement as a condition: its offset from the mean over the
    demos' initial states, in units of its spread there, clipped to ±4 (door: the handle's xyz, whose
    placement spread is only 0.16–0.39 σ of the state normalizer, so the nets barely saw where the handle
    is; envs without a contact point (pen, block): nothing). See :func:`contact_features`."""
    joint_goal_cond: bool = False
    """Joint model (with ``joint_state_cond``): also condition on (goal difference, keep flag) with the same
    classifier-free dropout as the state/action nets, so the labelled partial openings teach it where to
    stop; the planner then samples it with CFG on the goal (``PlanConfig.cfg_weight``) besides the guidance.
    Off: the paper's joint model, steered by guidance alone."""
    cond_dropout: float = 0.25
    """Probability of dropping the goal part of the condition (classifier-free training)."""
    methods: tuple[str, ...] = ("joint", "state", "action")
    """Which diffusion models to train."""
    seed: int = 0
    """Torch / numpy seed."""
    threads: int = 1
    """Torch CPU threads."""
    extra: dict = field(default_factory=dict)
    """Free-form notes stored with the checkpoint."""


class Normalizer:
    """Per-dimension z-scoring with a std floor (constant dims stay finite)."""

    def __init__(self, mean: np.ndarray, std: np.ndarray):
        self.mean = torch.as_tensor(mean, dtype=torch.float32)
        self.std = torch.as_tensor(np.maximum(std, 1e-2), dtype=torch.float32)

    @classmethod
    def fit(cls, x: np.ndarray) -> Normalizer:
        flat = x.reshape(-1, x.shape[-1])
        return cls(flat.mean(0), flat.std(0))

    def norm(self, x):
        return (x - self.mean) / self.std

    def unnorm(self, x):
        return x * self.std + self.mean

    def state_dict(self):
        return {"mean": self.mean.numpy(), "std": self.std.numpy()}


def goal_value(env: str, states: np.ndarray) -> np.ndarray:
    """Goal quantity of states [..., S] -> [..., K] (door: hinge angle, K = 1; see ``envs.goal_quantity``)."""
    return goal_quantity(env, states)


def _scheduler(n: int):
    from dexforge.errors import require

    diffusers = require("diffusers", "diffusion")
    return diffusers.DDPMScheduler(num_train_timesteps=n, beta_schedule="squaredcos_cap_v2", clip_sample=False)


def model_shapes(kind: str, sd: int, ad: int, gd: int = 1, joint_cond: bool = True, extra: int = 0,
                 joint_goal: bool = False) -> tuple[int, int]:
    """(transition dim, condition dim) of a diffusion model kind. Every model is conditioned on the
    normalized current state s_0 and ``extra`` contact-placement features (the joint model only with
    ``joint_cond``: without it the joint net has no condition; with ``joint_goal`` it also gets the goal part) (:func:`contact_features`); state/action models also get (goal difference [gd], keep flag) for CFG."""
    return {"joint": (ad + sd, sd + extra + (gd + 1 if joint_goal else 0) if joint_cond else 0), "state": (sd, sd + extra + gd + 1),
            "action": (ad, sd + extra + gd + 1)}[kind]


def lr_factor(k: int, cfg: TrainConfig) -> float:
    """Learning-rate multiplier at step ``k``: linear warmup, then a cosine from 1 to ``cfg.lr_final``."""
    import math

    if k < cfg.warmup:
        return (k + 1) / max(1, cfg.warmup)
    frac = min(1.0, (k - cfg.warmup) / max(1, cfg.steps - cfg.warmup))
    return cfg.lr_final + (1.0 - cfg.lr_final) * 0.5 * (1.0 + math.cos(math.pi * frac))


def fit_contact_features(env: str, states0: np.ndarray) -> dict | None:
    """Placement statistics of the contact point over initial states [N, S] (env units): ``{"idx", "mean",
    "std"}``, or None for envs without a contact point."""
    from dexforge.diffusion.envs import LAYOUTS

    c = LAYOUTS[env].contact
    if c is None:
        return None
    idx = list(range(c[0], c[1]))
    x = np.asarray(states0, dtype=np.float64)[:, idx]
    return {"idx": idx, "mean": x.mean(0).astype(np.float32), "std": np.maximum(x.std(0), 1e-3).astype(np.float32)}


def contact_features(stats: dict | None, states: torch.Tensor) -> torch.Tensor:
    """Contact-placement condition features of env-unit states [..., S] -> [..., k] (k = 0 without stats):
    (contact − mean) / std, clipped to ±4."""
    if not stats:
        return states[..., :0]
    x = states[..., stats["idx"]]
    return ((x - torch.as_tensor(stats["mean"])) / torch.as_tensor(stats["std"])).clamp(-4.0, 4.0)


def _save(bundle: dict, out: str | Path) -> None:
    import io

    from dexforge.utils.io import atomic_write_bytes

    buf = io.BytesIO()
    torch.save(bundle, buf)
    atomic_write_bytes(Path(out) / "model.pt", buf.getvalue())


def _train_dynamics(ds: TrajectoryDataset, snorm: Normalizer, anorm: Normalizer, cfg: TrainConfig, rng, log, t0,
                    extra: TrajectoryDataset | None = None):
    s_t, a_t, s_n, a_raw = [], [], [], []
    for d in (ds,) if extra is None else (ds, extra):
        for i, n in enumerate(d.lengths):
            s_t.append(d.states[i, :n])
            a_raw.append(d.actions[i, :n])
            s_n.append(d.states[i, 1 : n + 1])
    s_t, s_n = (snorm.norm(torch.as_tensor(np.concatenate(x))) for x in (s_t, s_n))  # [T, S]
    a_raw = torch.as_tensor(np.concatenate(a_raw))  # [T, A] env units
    a_t = anorm.norm(a_raw)  # [T, A] normalized
    sd, ad = ds.state_dim, ds.action_dim
    dyn, inv = DynamicsModel(sd, ad), InverseDynamics(sd, ad)
    dyn.fit_scale(s_t, s_n)
    opt = torch.optim.Adam(list(dyn.parameters()) + list(inv.parameters()), lr=1e-3)
    loss_d = loss_i = torch.zeros(())
    for _ in range(cfg.dyn_steps):
        b = torch.as_tensor(rng.integers(0, len(s_t), 256))
        loss_d = (((dyn(s_t[b], a_t[b]) - s_n[b]) / dyn.scale) ** 2).mean()
        loss_i = ((inv(s_t[b], s_n[b]) - a_raw[b]) ** 2).mean()  # inverse dynamics outputs env-unit actions
        opt.zero_grad()
        (loss_d + loss_i).backward()
        opt.step()
    ld, li = loss_d.item(), loss_i.item()
    log(f"dynamics: loss {ld:.4f}, inverse {li:.4f} ({time.time() - t0:.0f}s)")
    dyn.requires_grad_(False)
    return dyn, inv, ld, li


def train_all(ds: TrajectoryDataset, cfg: TrainConfig, out: str | Path | None = None, log=print,
              dyn_data: TrajectoryDataset | None = None) -> dict:
    """Train every model on ``ds``; returns the bundle. With ``out``, ``out/model.pt`` is written after the
    dynamics models and after each diffusion model (a usable checkpoint while later models train).
    ``dyn_data``: extra transitions (e.g. demos with action noise) for the dynamics and inverse-dynamics
    models only, so T is also right off the demonstrations' action manifold (the diffusion models never
    see them)."""
    from torch.optim.swa_utils import AveragedModel, get_ema_multi_avg_fn

    if cfg.prediction not in ("sample", "epsilon", "v"):
        raise ValueError(f"prediction must be 'sample', 'epsilon' or 'v', got {cfg.prediction!r}")
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    torch.set_num_threads(cfg.threads)
    t0 = time.time()
    H = cfg.horizon
    S_w, A_w, idx = ds.windows(H)  # [M, H, S], [M, H, A]
    # goal difference for classifier-free baselines: final hinge of the episode minus hinge at window start
    final_goal = goal_value(ds.env, ds.states[np.arange(len(ds.lengths)), ds.lengths])  # [N]
    gdiff = goal_difference(ds.env, final_goal[idx[:, 0]], goal_value(ds.env, S_w[:, 0])).astype(np.float32)  # [M, K]
    snorm, anorm = Normalizer.fit(ds.states), Normalizer.fit(ds.actions)
    Sn = snorm.norm(torch.as_tensor(S_w))  # [M, H, S]
    An = anorm.norm(torch.as_tensor(A_w))  # [M, H, A]
    G = torch.as_tensor(gdiff)  # [M, K]
    M, sd, ad = Sn.shape[0], ds.state_dim, ds.action_dim
    stats: dict = {"windows": int(M)}
    cstats = fit_contact_features(ds.env, ds.states[:, 0]) if cfg.cond_contact else None
    Ew = contact_features(cstats, torch.as_tensor(S_w[:, 0], dtype=torch.float32))  # [M, k]
    dyn, inv, stats["dyn_loss"], stats["inv_loss"] = _train_dynamics(ds, snorm, anorm, cfg, rng, log, t0, dyn_data)
    stats["dyn_extra_transitions"] = int(dyn_data.lengths.sum()) if dyn_data is not None else 0

    flat = snorm.norm(torch.as_tensor(ds.states.reshape(-1, sd)))
    aflat = anorm.norm(torch.as_tensor(ds.actions.reshape(-1, ad)))
    bundle = {"env": ds.env, "config": asdict(cfg), "snorm": snorm.state_dict(), "anorm": anorm.state_dict(),
              "srange": {"lo": flat.min(0).values.numpy(), "hi": flat.max(0).values.numpy()},
              "arange": {"lo": aflat.min(0).values.numpy(), "hi": aflat.max(0).values.numpy()},
              "state_dim": sd, "action_dim": ad, "dyn": dyn.state_dict(), "inv": inv.state_dict(), "models": {},
              "stats": stats, "goal_dim": int(G.shape[1]), "contact_stats": cstats}
    if out is not None:
        _save(bundle, out)

    sched = _scheduler(cfg.diffusion_steps)
    acp = sched.alphas_cumprod.float()  # [N]
    per_model_s = cfg.max_seconds / max(1, len(cfg.methods)) if cfg.max_seconds > 0 else float("inf")
    for kind in cfg.methods:
        if kind not in ("joint", "state", "action"):
            raise ValueError(f"unknown model kind {kind}")
        D, C = model_shapes(kind, sd, ad, int(G.shape[1]), cfg.joint_state_cond, int(Ew.shape[1]), cfg.joint_goal_cond)
        net = TemporalUnet(D, cfg.dim, cfg.mults, cond_dim=C)
        ema = AveragedModel(net, multi_avg_fn=get_ema_multi_avg_fn(cfg.ema)) if cfg.ema > 0 else None
        opt = torch.optim.AdamW(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
        sch = torch.optim.lr_scheduler.LambdaLR(opt, lambda k: lr_factor(k, cfg))
        known = torch.zeros(1, H, D, dtype=torch.bool)  # entries given at sampling time (s_0)
        if kind != "action":
            known[:, 0, D - sd :] = True
        wts = torch.ones(1, H, D)  # [1, H, D] per-entry loss weights, mean 1 over the unknown entries
        if kind == "joint":
            wts[..., :ad] = cfg.action_weight
        wts = wts.masked_fill(known, 0.0)
        wts = wts / wts.sum() * (~known).sum()
        tk = time.time()
        step, run_loss = 0, None
        for step in range(cfg.steps):
            b = torch.as_tensor(rng.integers(0, M, cfg.batch))
            s0 = Sn[b, 0]  # [B, S]
            if kind == "joint":
                x0 = torch.cat([An[b], Sn[b]], -1)  # [B, H, A+S]
            else:
                x0 = Sn[b] if kind == "state" else An[b]
            if kind == "joint" and not (cfg.joint_state_cond and cfg.joint_goal_cond):
                cond = torch.cat([s0, Ew[b]], -1) if cfg.joint_state_cond else None  # [B, S+k]
            else:
                keep = torch.as_tensor(rng.random(cfg.batch) >= cfg.cond_dropout, dtype=torch.float32)[:, None]
                cond = torch.cat([s0, Ew[b], G[b] * keep, keep], -1)  # [B, S+k+gd+1]
            t = torch.as_tensor(rng.integers(0, cfg.diffusion_steps, cfg.batch))
            noise = torch.randn_like(x0)
            ab = acp[t][:, None, None]
            xt = ab.sqrt() * x0 + (1 - ab).sqrt() * noise
            xt = torch.where(known, x0, xt)  # s_0 is always known (inpainted) at sampling time
            out_ = net(xt, t, cond)
            if cfg.prediction == "sample":
                x0_hat = out_
                err = (x0_hat - x0) ** 2
            elif cfg.prediction == "v":
                x0_hat = ab.sqrt() * xt - (1 - ab).sqrt() * out_
                err = (out_ - (ab.sqrt() * noise - (1 - ab).sqrt() * x0)) ** 2
            else:
                x0_hat = (xt - (1 - ab).sqrt() * out_) / ab.sqrt()
                err = (out_ - noise) ** 2
            loss = (err * wts).sum() / (~known).sum().clamp(min=1) / cfg.batch
            if kind == "joint" and cfg.dyn_loss_weight > 0:
                a_hat, s_hat = x0_hat[..., :ad], x0_hat[..., ad:]
                w = (ab.squeeze(-1) > 0.5).float()  # trust the x0 estimate only at low noise
                dl = ((dyn(s_hat[:, :-1], a_hat[:, :-1]) - s_hat[:, 1:]) ** 2).mean(-1)  # [B, H-1]
                loss = loss + cfg.dyn_loss_weight * (w * dl).mean()
            opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(net.parameters(), 1.0)
            opt.step()
            sch.step()
            if ema is not None:
                ema.update_parameters(net)
            lv = loss.item()
            run_loss = lv if run_loss is None else 0.98 * run_loss + 0.02 * lv
            if (step + 1) % max(1, cfg.steps // 10) == 0:
                log(f"{kind}: step {step + 1}/{cfg.steps} loss {run_loss:.4f} ({time.time() - t0:.0f}s)")
            if time.time() - tk > per_model_s:
                log(f"{kind}: time cap {per_model_s:.0f}s reached at step {step + 1}")
                break
        final = ema.module if ema is not None else net
        stats[f"{kind}_loss"] = run_loss
        stats[f"{kind}_steps"] = step + 1
        stats[f"{kind}_s"] = round(time.time() - tk, 1)
        stats[f"{kind}_params"] = int(sum(p.numel() for p in net.parameters()))
        bundle["models"][kind] = {k: v.detach().clone() for k, v in final.state_dict().items()}
        stats["train_s"] = time.time() - t0
        if out is not None:
            _save(bundle, out)
    stats["train_s"] = time.time() - t0
    return bundle
