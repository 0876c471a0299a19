"""Hammer demonstrator: MPPI with the simulator as the model and a dense staged cost.

Reuses the sampler of :mod:`dexforge.diffusion.mpc_expert` (smooth knot noise, exponentially weighted
update, warm-started receding horizon, batched ``mujoco.rollout``) with a hammer cost computed from the
rolled-out ``qpos``: the palm's distance to the handle, the hammer's height (lift), the head's distance to
the nail top and the nail's remaining travel to the env's goal site, plus a penalty while the hammer lies on
the table. Site positions come from ``mj_kinematics`` on a scratch ``MjData`` per rolled-out state (the palm
depends on the whole arm chain). Success is the env's own flag (nail top within 1 cm of ``nail_goal``).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from dexforge.diffusion.mpc_expert import MPPI, MPCConfig, SimRollout


@dataclass(frozen=True)
class HammerCostConfig:
    """Weights of the staged hammer cost (distances in m)."""

    w_reach: float = 1.0
    """Weight of |palm - handle grasp point| (the env's S_grasp site to the hammer body origin + offset)."""
    grasp_offset: float = 0.0
    """Grasp point along the handle's local x (m; negative = towards the head)."""
    w_lift: float = 4.0
    """Weight of max(0, lift_height - hammer height)."""
    lift_height: float = 0.12
    """Hammer body height (m) at which the lift term vanishes."""
    w_head: float = 2.0
    """Weight of |head (tool site) - nail top (S_target)|, gated by the grasp (see ``gate``)."""
    w_nail: float = 10.0
    """Weight of |nail top - nail goal| (the env's goal distance)."""
    w_table: float = 1.0
    """Penalty per step while the hammer body or head is below ``table_height``."""
    table_height: float = 0.04
    """Height (m) below which the hammer counts as lying on the table (the env's 0.04 m bar)."""
    gate: float = 1.0
    """Palm-handle distance (m) below which the head term gets its full weight (smooth gate; the default 1 m
    keeps it always on: gated at 0.06 m the head term never opened where the palm stayed > 8 cm from the
    handle; measured 3 of 9 successes gated at 0.06 m (w_head 1) vs 8 of 10 ungated (w_head 2))."""
    w_qvel: float = 0.0
    """Weight of the squared hammer velocity (calms the swing)."""
    w_success: float = 5.0
    """Bonus per step in which the env's goal test holds."""
    w_smooth: float = 0.02
    """Weight of the squared change between consecutive actions."""
    terminal_weight: float = 4.0
    """Multiplier on the final step's terms."""


@dataclass(frozen=True)
class HammerMPCConfig:
    """Sampler settings (the shared :class:`MPCConfig`) plus the hammer cost weights."""

    mpc: MPCConfig = field(default_factory=lambda: MPCConfig(
        n_samples=32, horizon=30, n_knots=4, sigma=0.3, temperature=0.1, first_iterations=3,
        episode_steps=100, plan_substeps=2))
    """Sampler / horizon / episode settings (the cost fields of MPCConfig are unused here)."""
    cost: HammerCostConfig = field(default_factory=HammerCostConfig)
    """Staged cost weights."""


def default_hammer_config() -> HammerMPCConfig:
    """Defaults used by :func:`collect_hammer_demos`."""
    return HammerMPCConfig()


class _AdroitRollout(SimRollout):
    """SimRollout with the Adroit action map (``act_mean + a * act_rng``, ``frame_skip``)."""

    def __init__(self, e, n_threads: int = 1, plan_substeps: int | None = None):
        # "pen" selects SimRollout's Adroit branch (frame_skip, act_mean / act_rng); nothing pen-specific
        super().__init__(e, "pen", n_threads=n_threads, plan_substeps=plan_substeps)
        self.env = "hammer"


class HammerCost:
    """Staged hammer cost terms from batched qpos via forward kinematics."""

    def __init__(self, e, cfg: HammerCostConfig):
        import mujoco

        self._mj = mujoco
        u = e.unwrapped
        self.u, self.cfg = u, cfg
        self.model = u.model
        self.data = mujoco.MjData(self.model)
        self.palm = u.S_grasp_site_id
        self.tool = u.tool_site_id
        self.nail = u.target_obj_site_id
        self.goal = u.goal_site_id
        self.obj = u.obj_body_id
        self.refresh_goal(e)

    def refresh_goal(self, e) -> None:
        """The nail board's height is drawn at reset (``model.body_pos``): nothing cached depends on it."""
        self.data.qpos[:] = e.unwrapped.data.qpos
        self._mj.mj_kinematics(self.model, self.data)

    def points(self, qpos: np.ndarray) -> dict[str, np.ndarray]:
        """World points [..., 3] (palm, grasp point, hammer, head, nail top, nail goal) for qpos [..., nq]."""
        flat = qpos.reshape(-1, qpos.shape[-1])  # [N, nq]
        out = np.empty((flat.shape[0], 6, 3))  # [N, 6, 3]
        d, m = self.data, self.model
        off = np.array([self.cfg.grasp_offset, 0.0, 0.0])
        for i, q in enumerate(flat):
            d.qpos[:] = q
            self._mj.mj_kinematics(m, d)
            out[i, 0] = d.site_xpos[self.palm]
            out[i, 1] = d.xpos[self.obj] + d.xmat[self.obj].reshape(3, 3) @ off
            out[i, 2] = d.xpos[self.obj]
            out[i, 3] = d.site_xpos[self.tool]
            out[i, 4] = d.site_xpos[self.nail]
            out[i, 5] = d.site_xpos[self.goal]
        out = out.reshape(*qpos.shape[:-1], 6, 3)
        keys = ("palm", "grasp", "hammer", "head", "nail", "goal")
        return {k: out[..., j, :] for j, k in enumerate(keys)}

    def step_terms(self, qpos: np.ndarray, qvel: np.ndarray) -> dict[str, np.ndarray]:
        """Per-step terms [...] (qpos [..., nq], qvel [..., nv])."""
        c = self.cfg
        p = self.points(qpos)
        reach = np.linalg.norm(p["palm"] - p["grasp"], axis=-1)
        goal_d = np.linalg.norm(p["nail"] - p["goal"], axis=-1)
        return {
            "reach": reach,
            "gate": 1.0 / (1.0 + np.exp((reach - c.gate) / 0.01)),
            "lift": np.maximum(c.lift_height - p["hammer"][..., 2], 0.0),
            "head": np.linalg.norm(p["head"] - p["nail"], axis=-1),
            "nail": goal_d,
            "table": ((p["hammer"][..., 2] < c.table_height) | (p["head"][..., 2] < c.table_height)).astype(float),
            "qvel": np.sum(qvel[..., 27:33] ** 2, -1),
            "success": (goal_d < 0.01).astype(float),
        }

    def per_step(self, t: dict[str, np.ndarray]) -> np.ndarray:
        """Weighted per-step cost [...] from :meth:`step_terms`."""
        c = self.cfg
        g = t["gate"]
        return (c.w_reach * t["reach"] + c.w_lift * t["lift"] + g * c.w_head * t["head"] + c.w_nail * t["nail"]
                + c.w_table * t["table"] + c.w_qvel * t["qvel"] - c.w_success * t["success"])


def hammer_sequence_cost(cost: HammerCost, qpos: np.ndarray, qvel: np.ndarray, actions: np.ndarray,
                         prev_action: np.ndarray) -> np.ndarray:
    """Total cost [K] of rolled-out sequences (qpos [K, H, nq], qvel [K, H, nv], actions [K, H, A])."""
    c = cost.cfg
    per = cost.per_step(cost.step_terms(qpos, qvel))  # [K, H]
    total = per[:, :-1].sum(-1) + c.terminal_weight * per[:, -1]
    da = np.diff(np.concatenate([np.broadcast_to(prev_action, actions[:, :1].shape), actions], 1), axis=1)
    return total + c.w_smooth * np.sum(da**2, axis=(1, 2))


class HammerMPPI(MPPI):
    """:class:`MPPI` with the staged hammer cost."""

    def __init__(self, e, cfg: HammerMPCConfig, rng: np.random.Generator):
        self.e, self.env, self.cfg, self.rng = e, "hammer", cfg.mpc, rng
        self.hcfg = cfg
        self.sim = _AdroitRollout(e, cfg.mpc.n_threads, cfg.mpc.plan_substeps)
        self.cost = HammerCost(e, cfg.cost)
        self.A = int(e.action_space.shape[0])
        self.reset()

    def improve(self) -> float:
        """One MPPI update of the plan; returns the lowest sampled cost."""
        c = self.cfg
        samples = np.clip(self.plan[None] + self._noise(), -1.0, 1.0)  # [K, H, A]
        qpos, qvel = self.sim.rollout(samples)
        costs = hammer_sequence_cost(self.cost, qpos, qvel, samples, self.prev)  # [K]
        lo = costs.min()
        spread = max(float(costs.mean() - lo), 1e-9)
        w = np.exp(-(costs - lo) / (c.temperature * spread))
        w /= w.sum()
        self.plan = np.einsum("k,kha->ha", w, samples)
        self.last_costs = costs
        return float(lo)

    def plan_cost(self) -> float:
        """Cost of the current plan (no perturbation) from the current state."""
        qpos, qvel = self.sim.rollout(self.plan[None])
        return float(hammer_sequence_cost(self.cost, qpos, qvel, self.plan[None], self.prev)[0])


def collect_hammer_demos(n_episodes: int = 20, *, seed: int = 0, goal_set: str = "full",
                         keep_failures: bool = False, config: HammerMPCConfig | None = None,
                         episode_steps: int | None = None):
    """MPPI hammer demos (AdroitHandHammer-v1, full drives); returns (TrajectoryDataset, stats).

    Success is the env's flag at the last step (nail top within 1 cm of the goal site); the stats add each
    episode's final and maximum nail depth (``final_depths``, ``max_depths``)."""
    from dexforge.diffusion.envs import hammer_depth
    from dexforge.diffusion.mpc_expert import collect_mpc_demos

    cfg = config or default_hammer_config()
    if episode_steps is not None:
        cfg = replace(cfg, mpc=replace(cfg.mpc, episode_steps=int(episode_steps)))
    return collect_mpc_demos("hammer", n_episodes, seed=seed, goal_set=goal_set, keep_failures=keep_failures,
                             config=cfg.mpc, planner=lambda e, rng: HammerMPPI(e, cfg, rng),
                             probe=("depth", hammer_depth), demonstrator="mppi-hammer")


__all__ = ["HammerCostConfig", "HammerMPCConfig", "HammerCost", "HammerMPPI", "default_hammer_config",
           "hammer_sequence_cost", "collect_hammer_demos"]
