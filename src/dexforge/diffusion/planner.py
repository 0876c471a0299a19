"""Sampling: DexHandDiff (joint state-action, guided) and the four baselines, with diffusers schedulers.

Guidance is applied to the model's x0 estimate at each denoising step (x0 ← x0 − λ∇E(x0), then the
noise estimate is recomputed), which works with DDPM, DDIM and DPM-Solver++ alike. s_0 is inpainted.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from dexforge.diffusion.envs import LAYOUTS, TaskSpec, goal_difference, goal_quantity
from dexforge.diffusion.guidance import (
    GuidanceWeights,
    contact_guidance,
    inhand_guidance,
    naive_goal_guidance,
    rollout_energy,
)
from dexforge.diffusion.model import DynamicsModel, InverseDynamics, TemporalUnet
from dexforge.diffusion.train import Normalizer, contact_features, model_shapes
from dexforge.errors import ConfigError

METHODS = ("ours", "diffuser-inpaint", "diffuser-guided", "decision-diffuser", "diffusion-policy")


@dataclass
class PlanConfig:
    """Sampling settings."""

    scheduler: str = "dpmsolver++"
    """ddpm | ddim | dpmsolver++."""
    steps: int = 8
    """Denoising steps at inference."""
    samples: int = 4
    """Candidates per plan for guided methods (lowest energy wins)."""
    guide_scale: float = 0.1
    """Step size λ of the x0 guidance update, as the per-entry RMS shift in normalized units."""
    guide_iters: int = 2
    """Gradient steps on x0 per denoising step."""
    cfg_weight: float = 1.5
    """Classifier-free guidance weight ω (Decision Diffuser / Diffusion Policy)."""
    block_norm: bool = False
    """Joint model: normalize the guidance step separately over the action block and the state block, so
    the actions move by ``guide_scale`` RMS even when the energy's gradient is mostly on states."""
    rollout_steps: int = 0
    """Ours: when > 0, evaluate the energy on a learned-dynamics rollout of the first ``rollout_steps``
    planned actions from s_0 (instead of the planned states), so the goal term reaches the actions directly."""
    action_lr: float = 0.0
    """Joint model with ``block_norm``: when > 0 the action block takes a plain gradient step
    ``action_lr * g_a``, clipped to ``guide_scale`` RMS, instead of a fixed ``guide_scale`` RMS step; a weak
    action gradient (e.g. while the door is latched and no action moves the goal) then moves the actions
    little instead of being blown up to the full step."""
    guide_until: float = 1.0
    """Fraction of the denoising steps, from the noisiest, that get the guidance update (1: all; 0.5: the
    first half only, so the last steps let the net make states and actions consistent again)."""
    replan: int = 0
    """Executed actions per plan in receding-horizon episodes (0: the task's ``replan``, 8 for the door)."""
    select_rollout: int = 0
    """Ours: when > 0, pick the candidate whose first ``select_rollout`` actions, rolled through the learned
    dynamics from s_0, score the lowest energy (what executing them is predicted to do), instead of the
    candidate whose planned states score lowest."""


def guidance_step(g: torch.Tensor, split: int = 0, action_lr: float = 0.0) -> torch.Tensor:
    """Unit-RMS direction of an energy gradient ``g`` [B, H, D] (per candidate); with ``split`` > 0 the first
    ``split`` entries of the last axis (the actions) and the rest (the states) are normalized separately.
    With ``action_lr`` > 0 the action block is ``action_lr * g_a`` with its RMS clipped to 1 instead."""

    def rms(x):
        return x.flatten(1).pow(2).mean(1).sqrt()[:, None, None]  # [B, 1, 1]

    def unit(x):
        return x / rms(x).clamp(min=1e-8)

    if split <= 0:
        return unit(g)
    ga = g[..., :split]
    if action_lr > 0:
        ga = action_lr * ga
        ga = ga / rms(ga).clamp(min=1.0)
    else:
        ga = unit(ga)
    return torch.cat([ga, unit(g[..., split:])], -1)


def make_scheduler(name: str, n_train: int, steps: int):
    from dexforge.errors import require

    diffusers = require("diffusers", "diffusion")
    # the planner hands the scheduler a (guided) x0 estimate, whatever the net predicts
    kw = dict(num_train_timesteps=n_train, beta_schedule="squaredcos_cap_v2", prediction_type="sample")
    if name == "ddpm":
        s = diffusers.DDPMScheduler(clip_sample=False, **kw)
    elif name == "ddim":
        s = diffusers.DDIMScheduler(clip_sample=False, **kw)
    elif name in ("dpmsolver++", "dpm"):
        s = diffusers.DPMSolverMultistepScheduler(algorithm_type="dpmsolver++", solver_order=2, **kw)
    else:
        raise ConfigError(f"unknown scheduler '{name}'; use ddpm, ddim or dpmsolver++", path="scheduler")
    s.set_timesteps(steps)
    return s


class Planner:
    """Loads a trained bundle and plans for one method."""

    def __init__(self, bundle: dict, method: str = "ours", cfg: PlanConfig | None = None,
                 weights: GuidanceWeights | None = None, guidance_fn=None):
        if method not in METHODS:
            raise ConfigError(f"unknown method '{method}'; choose one of: {', '.join(METHODS)}", path="--method")
        self.method, self.cfg = method, cfg or PlanConfig()
        self.env = bundle["env"]
        self.layout = LAYOUTS[self.env]
        tc = bundle["config"]
        self.H, self.n_train = tc["horizon"], tc["diffusion_steps"]
        sd, ad = bundle["state_dim"], bundle["action_dim"]
        self.sd, self.ad = sd, ad
        self.snorm = Normalizer(bundle["snorm"]["mean"], bundle["snorm"]["std"])
        an = bundle.get("anorm") or {"mean": np.zeros(ad), "std": np.ones(ad)}
        self.anorm = Normalizer(an["mean"], an["std"])
        self.prediction = tc.get("prediction", "epsilon")
        self.dyn = DynamicsModel(sd, ad)
        self.dyn.load_state_dict(bundle["dyn"])
        self.inv = InverseDynamics(sd, ad)
        self.inv.load_state_dict(bundle["inv"])
        for m in (self.dyn, self.inv):
            m.eval().requires_grad_(False)
        kind = {"ours": "joint", "diffusion-policy": "action"}.get(method, "state")
        if kind not in bundle["models"]:
            raise ConfigError(f"the run has no '{kind}' model needed by method '{method}'; retrain with it", path="RUN")
        dim, mults = tc["dim"], tuple(tc["mults"])
        self.gd = int(bundle.get("goal_dim", 1))  # goal-difference length the state/action nets were trained with
        self.contact_stats = bundle.get("contact_stats") if tc.get("cond_contact", False) else None
        self.joint_state_cond = bool(tc.get("joint_state_cond", True))
        n_extra = len(self.contact_stats["idx"]) if self.contact_stats else 0
        self.joint_goal_cond = kind == "joint" and self.joint_state_cond and bool(tc.get("joint_goal_cond", False))
        shapes = model_shapes(kind, sd, ad, self.gd, self.joint_state_cond, n_extra, self.joint_goal_cond)
        self.net = TemporalUnet(shapes[0], dim, mults, cond_dim=shapes[1])
        self.net.load_state_dict(bundle["models"][kind])
        self.net.eval().requires_grad_(False)
        self.kind = kind
        # x0 clamp box in normalized coordinates: data range ± 0.5 σ (states and actions)
        lo, hi = torch.as_tensor(bundle["srange"]["lo"]) - 0.5, torch.as_tensor(bundle["srange"]["hi"]) + 0.5
        alo, ahi = torch.as_tensor(bundle["arange"]["lo"]) - 0.5, torch.as_tensor(bundle["arange"]["hi"]) + 0.5
        self.lo = {"joint": torch.cat([alo, lo]), "state": lo, "action": alo}[kind]
        self.hi = {"joint": torch.cat([ahi, hi]), "state": hi, "action": ahi}[kind]
        self.weights = weights or GuidanceWeights()
        self.guidance_fn = guidance_fn
        self.params = int(sum(p.numel() for p in self.net.parameters()))
        self._sched = None
        self.trace: list | None = None  # set to [] to record per-step guidance gradient / shift RMS per block

    @classmethod
    def from_run(cls, run: str | Path, method: str = "ours", **kw) -> Planner:
        path = Path(run) / "model.pt"
        if not path.exists():
            raise ConfigError(f"no trained model at {path}; run `dexforge diffuse train` first", path="RUN")
        return cls(torch.load(path, weights_only=False), method, **kw)

    def x0_estimate(self, out: torch.Tensor, x: torch.Tensor, ab: torch.Tensor) -> torch.Tensor:
        """x0 estimate [B, H, D] from the net's output ``out`` at input ``x`` and noise level ᾱ = ``ab``."""
        if self.prediction == "sample":
            return out
        if self.prediction == "v":
            return ab.sqrt() * x - (1 - ab).sqrt() * out
        return (x - (1 - ab).sqrt() * out) / ab.sqrt()

    def _scheduler_alphas(self) -> torch.Tensor:
        """ᾱ of the training noise schedule [n_train]."""
        return make_scheduler("ddpm", self.n_train, 1).alphas_cumprod.float()

    # -- energies -------------------------------------------------------------------------------
    def _dyn_env_units(self, s, a):  # env-unit states [..., S] and actions [..., A] -> next states
        return self.snorm.unnorm(self.dyn(self.snorm.norm(s), self.anorm.norm(a)))

    def goal_vector(self, task: TaskSpec, goal=None) -> np.ndarray:
        """The planner goal [K] for ``task``: ``goal`` when given (per-episode goals from
        ``envs.reset_episode``), else the task's fixed scalar goal (door, hammer)."""
        if goal is not None:
            return np.asarray(goal, dtype=np.float64).reshape(-1)
        if not np.isfinite(task.goal):
            raise ConfigError(f"task '{task.name}' draws its goal per episode; pass the goal from "
                              "envs.reset_episode to plan()", path="goal")
        return np.array([task.goal])

    def context(self, task: TaskSpec, goal=None) -> dict:
        L = self.layout
        g = self.goal_vector(task, goal)  # [K]
        if L.goal_kind == "vector" and len(L.goal_idx) == 1:  # scalar goal on one entry (door, hammer)
            gi, gv = L.goal_idx[0], float(g[0])
        else:
            gi, gv = list(L.goal_idx), torch.as_tensor(g, dtype=torch.float32)
        return {"goal": gv, "goal_idx": gi, "goal_kind": L.goal_kind, "palm": L.palm, "contact": L.contact,
                "palm_rel": L.palm_rel, "obj_idx": list(L.obj) + list(L.goal_idx), "hand": L.hand,
                "weights": self.weights, "dynamics": self._dyn_env_units, "state_std": self.snorm.std,
                "task": task.name}

    def _inpaint_goal(self, g: np.ndarray) -> tuple[list[int], torch.Tensor]:
        """(state indices, normalized values) that goal inpainting fixes in the last planned state."""
        L = self.layout
        idx = list(L.goal_idx)
        if L.goal_kind == "yaw":  # a pure z-rotation quaternion for the goal yaw
            vals = np.array([np.cos(g[0] / 2), 0.0, 0.0, np.sin(g[0] / 2)])
        else:
            vals = np.broadcast_to(g, (len(idx),)).copy()
        v = torch.as_tensor(vals, dtype=torch.float32)
        return idx, (v - self.snorm.mean[idx]) / self.snorm.std[idx]

    def energy_fn(self):
        if self.method == "ours":
            if self.guidance_fn is not None:
                return self.guidance_fn
            contact = self.layout.palm is not None or self.layout.palm_rel is not None
            base = contact_guidance if contact else inhand_guidance
            if self.cfg.rollout_steps > 0 and self.kind == "joint":
                return rollout_energy(base, self.cfg.rollout_steps)
            return base
        if self.method == "diffuser-guided":
            return naive_goal_guidance
        return None

    def _split(self, x):  # x normalized [B, H, D] -> env-unit dict
        if self.kind == "joint":
            return {"actions": self.anorm.unnorm(x[..., : self.ad]), "states": self.snorm.unnorm(x[..., self.ad :])}
        return {"actions": None, "states": self.snorm.unnorm(x)}

    # -- sampling -------------------------------------------------------------------------------
    @torch.no_grad()
    def plan(self, state: np.ndarray, task: TaskSpec, generator: torch.Generator | None = None, goal=None):
        """Plan from ``state`` [S] towards ``goal`` [K] (default: the task's fixed goal). Returns
        (actions [H, A] in env units [-1, 1] or None, states [H, S] or None)."""
        cfg = self.cfg
        s0n = self.snorm.norm(torch.as_tensor(state, dtype=torch.float32))  # [S]
        gvec = self.goal_vector(task, goal)  # [K]
        gd = goal_difference(self.env, gvec, goal_quantity(self.env, np.asarray(state, dtype=np.float64)))  # [K]
        gdiff = torch.tensor(gd[None, : self.gd], dtype=torch.float32)  # [1, gd]
        efn = self.energy_fn()
        B = cfg.samples if efn is not None else 1
        D = {"joint": self.ad + self.sd, "state": self.sd, "action": self.ad}[self.kind]
        use_goal = self.method in ("decision-diffuser", "diffusion-policy") or self.joint_goal_cond
        ext = contact_features(self.contact_stats, torch.as_tensor(state, dtype=torch.float32))[None]  # [1, k]
        if self.kind == "joint" and not self.joint_goal_cond:  # [B, S+k]: s_0, contact placement (or None)
            cond = torch.cat([s0n[None], ext], -1).expand(B, -1) if self.joint_state_cond else None
        else:  # [B, S+k+gd+1]: s_0, contact placement, goal difference, keep flag (0 = unconditional)
            keep = torch.ones(1, 1) if use_goal else torch.zeros(1, 1)
            cond = torch.cat([s0n[None], ext, gdiff * keep, keep], -1).expand(B, -1)
        cond_u = (torch.cat([s0n[None], ext, torch.zeros(1, self.gd + 1)], -1).expand(B, -1)
                  if self.kind != "joint" or self.joint_goal_cond else None)
        if self._sched is None:
            self._sched = make_scheduler(cfg.scheduler, self.n_train, cfg.steps)
        sched = self._sched
        sched.set_timesteps(cfg.steps)  # also resets the multistep solver's history
        x = torch.randn((B, self.H, D), generator=generator)
        ctx = self.context(task, gvec)
        gidx, goal_n = self._inpaint_goal(gvec)

        def inpaint(x):
            if self.kind == "joint":
                x[:, 0, self.ad :] = s0n
            elif self.kind == "state":
                x[:, 0] = s0n
                if self.method == "diffuser-inpaint":
                    x[:, -1, gidx] = goal_n
            return x

        x = inpaint(x)
        acp = sched.alphas_cumprod
        split = cfg.block_norm and self.kind == "joint"
        n_guided = int(np.ceil(cfg.guide_until * len(sched.timesteps)))
        for i, t in enumerate(sched.timesteps):
            out = self.net(x, t, cond)
            if use_goal and cfg.cfg_weight != 1.0:
                out_u = self.net(x, t, cond_u)
                out = out_u + cfg.cfg_weight * (out - out_u)
            x0 = self.x0_estimate(out, x, acp[int(t)].float())
            if efn is not None and i < n_guided:
                with torch.enable_grad():
                    for _ in range(cfg.guide_iters):
                        x0 = x0.detach().requires_grad_(True)
                        e = efn(self._split(x0), ctx).sum()
                        (g,) = torch.autograd.grad(e, x0)
                        step = cfg.guide_scale * guidance_step(g, self.ad if split else 0,
                                                               cfg.action_lr / max(cfg.guide_scale, 1e-8))
                        if self.trace is not None and self.kind == "joint":
                            ad = self.ad
                            self.trace.append({"step": i, "grad_rms_actions": float(g[..., :ad].pow(2).mean().sqrt()),
                                               "grad_rms_states": float(g[..., ad:].pow(2).mean().sqrt()),
                                               "shift_rms_actions": float(step[..., :ad].pow(2).mean().sqrt()),
                                               "shift_rms_states": float(step[..., ad:].pow(2).mean().sqrt())})
                        x0 = x0 - step
            x0 = inpaint(torch.maximum(torch.minimum(x0.detach(), self.hi), self.lo))
            x = sched.step(x0, t, x).prev_sample
            x = inpaint(x)
        if efn is not None and B > 1:
            sel = efn
            if self.method == "ours" and self.kind == "joint" and cfg.select_rollout > 0 and cfg.rollout_steps <= 0:
                sel = rollout_energy(efn, cfg.select_rollout)
            e = sel(self._split(x), ctx)  # [B]
            x = x[int(torch.argmin(e))][None]
        x = x[0]
        if self.kind == "joint":
            acts = self.anorm.unnorm(x[:, : self.ad]).clamp(-1, 1)
            return acts.numpy(), self.snorm.unnorm(x[:, self.ad :]).numpy()
        if self.kind == "state":
            return None, self.snorm.unnorm(x).numpy()
        return self.anorm.unnorm(x).clamp(-1, 1).numpy(), None

    @torch.no_grad()
    def inverse_action(self, state: np.ndarray, next_state: np.ndarray) -> np.ndarray:
        """a = I(s, s') for state-only methods, env-unit action [A]."""
        s = self.snorm.norm(torch.as_tensor(state, dtype=torch.float32))
        sn = self.snorm.norm(torch.as_tensor(next_state, dtype=torch.float32))
        return self.inv(s[None], sn[None])[0].numpy()
