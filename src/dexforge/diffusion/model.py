"""Networks: a temporal U-Net noise predictor over trajectories, and MLP dynamics / inverse dynamics."""

from __future__ import annotations

import math

import torch
from torch import nn


def _timestep_embedding(t: torch.Tensor, dim: int) -> torch.Tensor:
    half = dim // 2
    freqs = torch.exp(-math.log(10000.0) * torch.arange(half, dtype=torch.float32, device=t.device) / half)
    ang = t.float()[:, None] * freqs[None]
    return torch.cat([ang.sin(), ang.cos()], dim=-1)  # [B, dim]


class _ResBlock(nn.Module):
    def __init__(self, cin: int, cout: int, emb: int, k: int = 5):
        super().__init__()
        self.c1 = nn.Conv1d(cin, cout, k, padding=k // 2)
        self.c2 = nn.Conv1d(cout, cout, k, padding=k // 2)
        self.n1 = nn.GroupNorm(8, cout)
        self.n2 = nn.GroupNorm(8, cout)
        self.emb = nn.Linear(emb, cout)
        self.skip = nn.Conv1d(cin, cout, 1) if cin != cout else nn.Identity()

    def forward(self, x, e):  # x [B, C, H], e [B, E]
        h = nn.functional.mish(self.n1(self.c1(x)))
        h = h + self.emb(e)[:, :, None]
        h = nn.functional.mish(self.n2(self.c2(h)))
        return h + self.skip(x)


class TemporalUnet(nn.Module):
    """ε_θ(τ^i, i [, y]) over trajectories τ of shape [B, H, D]; H must be divisible by 2**(len(mults)-1).

    ``cond_dim > 0`` adds a conditioning vector y (goal difference, current state) embedded next to the
    diffusion step; passing ``cond=None`` uses a learned null embedding (classifier-free guidance)."""

    def __init__(self, transition_dim: int, dim: int = 32, mults: tuple[int, ...] = (1, 2, 4), cond_dim: int = 0):
        super().__init__()
        self.transition_dim, self.cond_dim = transition_dim, cond_dim
        emb = dim * 4
        self.t_mlp = nn.Sequential(nn.Linear(dim, emb), nn.Mish(), nn.Linear(emb, emb))
        self.dim = dim
        if cond_dim:
            self.c_mlp = nn.Sequential(nn.Linear(cond_dim, emb), nn.Mish(), nn.Linear(emb, emb))
            self.null = nn.Parameter(torch.zeros(emb))
        chans = [transition_dim] + [dim * m for m in mults]
        self.downs, self.ups = nn.ModuleList(), nn.ModuleList()
        for i in range(len(mults)):
            last = i == len(mults) - 1
            self.downs.append(nn.ModuleList([_ResBlock(chans[i], chans[i + 1], emb),
                                             nn.Conv1d(chans[i + 1], chans[i + 1], 3, 2, 1) if not last else nn.Identity()]))
        self.mid = _ResBlock(chans[-1], chans[-1], emb)
        for i in reversed(range(1, len(mults))):
            self.ups.append(nn.ModuleList([_ResBlock(chans[i + 1] * 2, chans[i], emb),
                                           nn.ConvTranspose1d(chans[i], chans[i], 4, 2, 1)]))
        self.final = nn.Sequential(_ResBlockNoEmb(dim * mults[0] * 2, dim), nn.Conv1d(dim, transition_dim, 1))

    def forward(self, x: torch.Tensor, t: torch.Tensor, cond: torch.Tensor | None = None) -> torch.Tensor:
        e = self.t_mlp(_timestep_embedding(t.reshape(-1).expand(x.shape[0]), self.dim))  # [B, E]
        if self.cond_dim:
            e = e + (self.c_mlp(cond) if cond is not None else self.null[None])
        h = x.transpose(1, 2)  # [B, D, H]
        skips = []
        for block, down in self.downs:
            h = block(h, e)
            skips.append(h)
            h = down(h)
        h = self.mid(h, e)
        for block, up in self.ups:
            h = block(torch.cat([h, skips.pop()], 1), e)
            h = up(h)
        h = self.final[0](torch.cat([h, skips.pop()], 1))
        return self.final[1](h).transpose(1, 2)  # [B, H, D]


class _ResBlockNoEmb(nn.Module):
    def __init__(self, cin: int, cout: int, k: int = 5):
        super().__init__()
        self.c = nn.Conv1d(cin, cout, k, padding=k // 2)
        self.n = nn.GroupNorm(8, cout)

    def forward(self, x):
        return nn.functional.mish(self.n(self.c(x)))


class MLP(nn.Module):
    """Plain MLP with Mish activations."""

    def __init__(self, din: int, dout: int, hidden: int = 256, layers: int = 3):
        super().__init__()
        mods, d = [], din
        for _ in range(layers - 1):
            mods += [nn.Linear(d, hidden), nn.Mish()]
            d = hidden
        mods.append(nn.Linear(d, dout))
        self.net = nn.Sequential(*mods)

    def forward(self, x):
        return self.net(x)


class DynamicsModel(nn.Module):
    """T(s, a) -> s' in normalized coordinates, predicted as a residual s + scale ⊙ Δ, where ``scale`` is
    the per-dimension std of one-step changes (set by :meth:`fit_scale`), so Δ is O(1) for every dim."""

    def __init__(self, state_dim: int, action_dim: int, hidden: int = 256):
        super().__init__()
        self.net = MLP(state_dim + action_dim, state_dim, hidden)
        self.register_buffer("scale", torch.ones(state_dim))

    def fit_scale(self, s: torch.Tensor, s_next: torch.Tensor) -> None:
        self.scale.copy_((s_next - s).reshape(-1, s.shape[-1]).std(0).clamp(min=1e-4))

    def forward(self, s, a):  # [..., S], [..., A] -> [..., S]
        return s + self.scale * self.net(torch.cat([s, a], -1))


class InverseDynamics(nn.Module):
    """I(s, s') -> a (normalized), used by the state-only Diffuser / Decision Diffuser baselines."""

    def __init__(self, state_dim: int, action_dim: int, hidden: int = 256):
        super().__init__()
        self.net = MLP(2 * state_dim, action_dim, hidden)

    def forward(self, s, s_next):
        return torch.tanh(self.net(torch.cat([s, s_next], -1)))
