"""Training: dynamics T(s,a), inverse dynamics, and the three diffusion models (joint state-action for
DexHandDiff, state-only for Diffuser / Decision Diffuser, action-only for Diffusion Policy)."""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch

from dexforge.diffusion.data import TrajectoryDataset
from dexforge.diffusion.envs import LAYOUTS
from dexforge.diffusion.model import DynamicsModel, InverseDynamics, TemporalUnet


@dataclass
class TrainConfig:
    """Training budget and model sizes."""

    horizon: int = 32
    """Planning horizon H (door 32, others 16)."""
    dim: int = 32
    """U-Net base channel width."""
    mults: tuple[int, ...] = (1, 2)
    """U-Net channel multipliers per resolution."""
    diffusion_steps: int = 100
    """Number of training diffusion steps N."""
    steps: int = 1000
    """Gradient steps per diffusion model."""
    dyn_steps: int = 600
    """Gradient steps for the dynamics and inverse-dynamics models."""
    batch: int = 32
    """Batch size."""
    lr: float = 1e-3
    """Adam learning rate (diffusion models)."""
    dyn_loss_weight: float = 0.1
    """Weight of the dynamics-consistency loss on the joint model's x0 prediction."""
    cond_dropout: float = 0.25
    """Probability of dropping the condition (classifier-free training)."""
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
    """Scalar goal quantity of states [..., S] (door: hinge angle)."""
    return states[..., LAYOUTS[env].goal_idx[0]]


def _scheduler(n: int):
    from dexforge.errors import require

    diffusers = require("diffusers", "diffusion")
    return diffusers.DDPMScheduler(num_train_timesteps=n, beta_schedule="squaredcos_cap_v2", clip_sample=False)


def train_all(ds: TrajectoryDataset, cfg: TrainConfig, out: str | Path | None = None, log=print) -> dict:
    """Train every model on ``ds``; returns the bundle (and saves ``out/model.pt`` when given)."""
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    torch.set_num_threads(cfg.threads)
    t0 = time.time()
    H = cfg.horizon
    S_w, A_w, idx = ds.windows(H)  # [M, H, S], [M, H, A]
    # goal difference for classifier-free baselines: final hinge of the episode minus hinge at window start
    final_goal = goal_value(ds.env, ds.states[np.arange(len(ds.lengths)), ds.lengths])  # [N]
    gdiff = (final_goal[idx[:, 0]] - goal_value(ds.env, S_w[:, 0]))[:, None].astype(np.float32)  # [M, 1]
    snorm, anorm = Normalizer.fit(ds.states), Normalizer(np.zeros(ds.action_dim), np.ones(ds.action_dim))
    Sn = snorm.norm(torch.as_tensor(S_w))  # [M, H, S]
    An = anorm.norm(torch.as_tensor(A_w))  # [M, H, A]
    G = torch.as_tensor(gdiff)
    M, sd, ad = Sn.shape[0], ds.state_dim, ds.action_dim
    stats = {"windows": int(M)}

    # transitions for dynamics models (valid steps only)
    s_t, a_t, s_n = [], [], []
    for i, n in enumerate(ds.lengths):
        s_t.append(ds.states[i, :n])
        a_t.append(ds.actions[i, :n])
        s_n.append(ds.states[i, 1 : n + 1])
    s_t, s_n = (snorm.norm(torch.as_tensor(np.concatenate(x))) for x in (s_t, s_n))
    a_t = anorm.norm(torch.as_tensor(np.concatenate(a_t)))
    dyn, inv = DynamicsModel(sd, ad), InverseDynamics(sd, ad)
    dyn.fit_scale(s_t, s_n)
    opt = torch.optim.Adam(list(dyn.parameters()) + list(inv.parameters()), lr=1e-3)
    for _ in range(cfg.dyn_steps):
        b = torch.as_tensor(rng.integers(0, len(s_t), 256))
        loss_d = (((dyn(s_t[b], a_t[b]) - s_n[b]) / dyn.scale) ** 2).mean()
        loss_i = ((inv(s_t[b], s_n[b]) - a_t[b]) ** 2).mean()
        opt.zero_grad()
        (loss_d + loss_i).backward()
        opt.step()
    stats["dyn_loss"], stats["inv_loss"] = float(loss_d), float(loss_i)
    log(f"dynamics: loss {float(loss_d):.4f}, inverse {float(loss_i):.4f} ({time.time() - t0:.0f}s)")
    dyn.requires_grad_(False)

    sched = _scheduler(cfg.diffusion_steps)
    acp = sched.alphas_cumprod  # [N]
    models = {}
    for kind in cfg.methods:
        if kind == "joint":
            net = TemporalUnet(ad + sd, cfg.dim, cfg.mults)
        elif kind == "state":
            net = TemporalUnet(sd, cfg.dim, cfg.mults, cond_dim=1)
        elif kind == "action":
            net = TemporalUnet(ad, cfg.dim, cfg.mults, cond_dim=sd + 1)
        else:
            raise ValueError(f"unknown model kind {kind}")
        opt = torch.optim.Adam(net.parameters(), lr=cfg.lr)
        for step in range(cfg.steps):
            b = torch.as_tensor(rng.integers(0, M, cfg.batch))
            if kind == "joint":
                x0, cond = torch.cat([An[b], Sn[b]], -1), None
            elif kind == "state":
                x0, cond = Sn[b], G[b]
            else:
                x0, cond = An[b], torch.cat([Sn[b, 0], G[b]], -1)
            if cond is not None and rng.random() < cfg.cond_dropout:
                cond = None
            t = torch.as_tensor(rng.integers(0, cfg.diffusion_steps, cfg.batch))
            noise = torch.randn_like(x0)
            ab = acp[t].float()[:, None, None]
            xt = ab.sqrt() * x0 + (1 - ab).sqrt() * noise
            if kind == "joint":
                xt[:, 0, ad:] = x0[:, 0, ad:]  # s_0 is always known (inpainted) at sampling time
            eps = net(xt, t, cond)
            loss = ((eps - noise) ** 2).mean()
            if kind == "joint" and cfg.dyn_loss_weight > 0:
                x0_hat = (xt - (1 - ab).sqrt() * eps) / ab.sqrt()
                a_hat, s_hat = x0_hat[..., :ad], x0_hat[..., ad:]
                w = (ab.squeeze(-1) > 0.5).float()  # trust the x0 estimate only at low noise
                dl = ((dyn(s_hat[:, :-1], a_hat[:, :-1]) - s_hat[:, 1:]) ** 2).mean(-1)
                loss = loss + cfg.dyn_loss_weight * (w * dl).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
            if (step + 1) % max(1, cfg.steps // 4) == 0:
                log(f"{kind}: step {step + 1}/{cfg.steps} loss {float(loss):.4f} ({time.time() - t0:.0f}s)")
        stats[f"{kind}_loss"] = float(loss)
        stats[f"{kind}_params"] = int(sum(p.numel() for p in net.parameters()))
        models[kind] = net.eval()
    stats["train_s"] = time.time() - t0
    flat = snorm.norm(torch.as_tensor(ds.states.reshape(-1, sd)))
    srange = {"lo": flat.min(0).values.numpy(), "hi": flat.max(0).values.numpy()}
    bundle = {"env": ds.env, "config": asdict(cfg), "snorm": snorm.state_dict(), "srange": srange, "state_dim": sd, "action_dim": ad,
              "dyn": dyn.state_dict(), "inv": inv.state_dict(), "models": {k: v.state_dict() for k, v in models.items()},
              "stats": stats}
    if out is not None:
        import io

        from dexforge.utils.io import atomic_write_bytes

        buf = io.BytesIO()
        torch.save(bundle, buf)
        atomic_write_bytes(Path(out) / "model.pt", buf.getvalue())
    return bundle
